"""The Hessian of a candidate at the origin, in any dimension."""

from __future__ import annotations

import numpy as np
import torch

from roacert.systems._autograd import checked_output, jacobian_rows
from roacert.systems._base import _positive_int

__all__ = ["hessian_at_origin"]


def hessian_at_origin(V, dim, device="cpu", chunk=None):
    """Hessian ``d^2 V / dx^2`` at the origin, float64, by batched autograd.

    The gradient of ``V`` is recorded once with ``create_graph=True`` at ``x = 0``;
    the Hessian's rows are its vector-Jacobian products with the unit vectors
    (Hessian-vector products), a chunk of rows per backward pass under ``vmap``.

    Parameters
    ----------
    V : callable
        Maps a ``(batch, dim)`` tensor to a ``(batch,)`` tensor, twice
        differentiable by autograd at the origin. A candidate with a
        ``hessian_at_origin()`` method (:class:`QuadraticLyapunov`,
        :class:`NeuralLyapunov`, ...) returns that closed form instead.
    dim : int
        State dimension.
    device : torch.device or str, default="cpu"
        Where ``V`` is evaluated (that of a candidate whose parameters live on a GPU).
    chunk : int, default=None
        Rows per batched product. None bounds each chunk's cotangents to ``2**22``
        entries (32 MiB in float64), e.g. 838 rows at ``dim = 5000``.

    Returns
    -------
    H : ndarray of shape (dim, dim)

    Raises
    ------
    SystemShapeError
        If ``V`` does not return one torch value per state, or its value does not
        depend on the state through autograd.

    Examples
    --------
    >>> from roacert.lyapunov import hessian_at_origin
    >>> hessian_at_origin(lambda x: (x ** 2).sum(-1), dim=2)
    array([[2., 0.],
           [0., 2.]])
    """
    method = getattr(V, "hessian_at_origin", None)
    if callable(method):
        return np.asarray(method(), dtype=np.float64)
    dim = _positive_int(dim, "dim")
    x0 = torch.zeros(1, dim, dtype=torch.float64, device=device, requires_grad=True)
    v = checked_output(V, x0, 1, "V")
    (g,) = torch.autograd.grad(v.sum(), x0, create_graph=True)
    if not g.requires_grad:  # V is linear near 0: its Hessian vanishes
        return np.zeros((dim, dim))
    H = jacobian_rows(g.reshape(1, dim), x0, chunk=chunk)
    return H.detach().cpu().numpy().astype(np.float64)
