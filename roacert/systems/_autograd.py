"""Derivatives at the origin by batched vector-Jacobian products, in any dimension.

One evaluation of the function at the origin records its graph; the rows of the
Jacobian are then vector-Jacobian products with the unit vectors, taken a chunk
at a time under ``vmap`` (``torch.autograd.grad(..., is_grads_batched=True)``),
so the cost is one batched backward pass per chunk instead of one backward pass
per row, and memory stays bounded by the chunk size.
"""

from __future__ import annotations

import torch

from roacert.exceptions import SystemShapeError

__all__ = ["default_chunk", "jacobian_rows", "checked_output"]

# Entries of one chunk of cotangents (and of each batched intermediate it makes):
# 2**22 float64 entries are 32 MiB.
_CHUNK_ENTRIES = 2 ** 22


def default_chunk(n_rows, n_cols):
    """Rows per batched product: at most ``2**22 / n_cols``, at least 1."""
    return max(1, min(int(n_rows), _CHUNK_ENTRIES // max(int(n_cols), 1)))


def _numpy_hint(what):
    return (f"{what} must be written with torch operations on torch tensors (torch.sin, "
            "not np.sin; no .numpy(), .item() or torch.tensor(...) of its own values), so "
            "that autograd can differentiate it")


def checked_output(fn, x, n_out, what):
    """``fn(x)`` as a ``(1, n_out)`` tensor, with errors that name the cause and the fix.

    Parameters
    ----------
    fn : callable
        Evaluated at ``x``.
    x : torch.Tensor of shape (1, n)
        A leaf that requires grad.
    n_out : int
        Number of outputs expected.
    what : str
        Name of ``fn`` in the messages ("the system", "V").

    Raises
    ------
    SystemShapeError
        If ``fn`` does not return a torch tensor, returns the wrong number of values,
        or its output does not depend on ``x`` through autograd.
    """
    try:
        y = fn(x)
    except RuntimeError as exc:
        if "numpy" in str(exc).lower():  # np.* called on a tensor that requires grad
            raise SystemShapeError(f"{what} called numpy on a torch tensor ({exc}); "
                                   f"{_numpy_hint(what)}.") from exc
        raise
    if not isinstance(y, torch.Tensor):
        raise SystemShapeError(
            f"{what} returned {type(y).__module__}.{type(y).__name__}, not a torch.Tensor; "
            f"{_numpy_hint(what)}.")
    if y.numel() != n_out:
        raise SystemShapeError(
            f"{what} returned {y.numel()} values for one state of dimension "
            f"{x.shape[-1]}; it must return {n_out}.")
    if not y.requires_grad:
        raise SystemShapeError(
            f"the output of {what} does not depend on its input through autograd (it has "
            f"no grad_fn), so its derivatives at the origin cannot be taken: {what} was "
            "computed outside torch (numpy, .item(), .detach(), or torch.tensor(...) of "
            f"a computed value) or ignores its input; {_numpy_hint(what)}.")
    return y.reshape(1, n_out)


def jacobian_rows(y, x, chunk=None):
    """The Jacobian ``dy/dx`` of a recorded graph, by chunks of batched VJPs.

    Parameters
    ----------
    y : torch.Tensor of shape (1, m)
        Output recorded from ``x``.
    x : torch.Tensor of shape (1, n)
        The leaf ``y`` was computed from.
    chunk : int, default=None
        Rows per batched product; None for :func:`default_chunk`; 1 for one plain
        backward pass per row (no ``vmap``).

    Returns
    -------
    J : torch.Tensor of shape (m, n)
        ``J[i, j] = d y_i / d x_j``, in the dtype and on the device of ``x``.
    """
    m, n = y.shape[-1], x.shape[-1]
    chunk = default_chunk(m, n) if chunk is None else max(1, int(chunk))
    rows = []
    for start in range(0, m, chunk):
        c = min(chunk, m - start)
        E = torch.zeros(c, 1, m, dtype=y.dtype, device=y.device)
        E[torch.arange(c), 0, torch.arange(start, start + c)] = 1.0
        g = _batched_vjp(y, x, E) if c > 1 else None
        if g is None:  # one plain backward pass per row
            g = torch.stack([_vjp_or_zeros(y, x, E[k]) for k in range(c)])
        rows.append(g.reshape(c, n))
    return torch.cat(rows)


def _batched_vjp(y, x, E):
    """``E[k] @ dy/dx`` for every ``k`` under ``vmap``; None where an op has no batching rule."""
    try:
        (g,) = torch.autograd.grad(y, x, E, retain_graph=True, is_grads_batched=True,
                                   allow_unused=True)
    except RuntimeError:
        return None
    return torch.zeros((E.shape[0],) + tuple(x.shape), dtype=x.dtype,
                       device=x.device) if g is None else g


def _vjp_or_zeros(y, x, e):
    (g,) = torch.autograd.grad(y, x, e, retain_graph=True, allow_unused=True)
    return torch.zeros_like(x) if g is None else g
