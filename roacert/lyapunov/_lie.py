"""Lie derivative ``Vdot = grad V(x) . f(x)`` by automatic differentiation."""

from __future__ import annotations

import torch

from roacert.exceptions import SystemShapeError

__all__ = ["lie_derivative"]


def _describe(t):
    return f"shape {tuple(t.shape)}, dtype {t.dtype}, device {t.device}"


def lie_derivative(system, V, x, create_graph=False, return_grad=False):
    """Value and Lie derivative of a candidate along a system.

    Parameters
    ----------
    system : callable with attribute ``dim``
        Maps a ``(batch, dim)`` tensor to a ``(batch, dim)`` tensor.
    V : callable
        Maps a ``(batch, dim)`` tensor to a ``(batch,)`` tensor.
    x : torch.Tensor of shape (batch, dim)
        States. If ``x`` requires grad it is used as it is (with ``create_graph``
        the results stay connected to whatever ``x`` was computed from); otherwise
        a leaf copy requiring grad is made.
    create_graph : bool, default=False
        Keep the graph so that ``v`` and ``vdot`` can themselves be differentiated
        (with respect to ``x`` or to parameters of ``V`` or ``f``). Set it whenever
        a gradient of them is needed: without it every result is detached.
    return_grad : bool, default=False
        Also return ``grad V(x)`` (the sampler uses it as the normal of the
        level set).

    Returns
    -------
    v : torch.Tensor of shape (batch,)
        ``V(x)``.
    vdot : torch.Tensor of shape (batch,)
        ``dV/dt = grad V(x) . f(x)``. Detached unless ``create_graph``.
    grad_v : torch.Tensor of shape (batch, dim)
        ``grad V(x)``, only when ``return_grad`` is True.

    Raises
    ------
    SystemShapeError
        If ``x``, ``f(x)`` or ``V(x)`` do not have the shapes, dtype and device
        above; the message says what to change.
    """
    if not isinstance(x, torch.Tensor):
        raise SystemShapeError(
            f"x must be a torch.Tensor of shape (batch, dim), got {type(x).__name__}; "
            "convert it with torch.as_tensor(x, dtype=torch.float64)."
        )
    dim = getattr(system, "dim", None)
    if x.ndim != 2:
        raise SystemShapeError(
            f"x must have shape (batch, dim), got {_describe(x)}; use x.reshape(-1, dim) "
            "(a single state is x[None, :])."
        )
    if dim is not None and x.shape[1] != dim:
        raise SystemShapeError(
            f"x has {x.shape[1]} columns but the system has dim = {dim}; pass states of "
            f"shape (batch, {dim})."
        )
    if not x.is_floating_point():
        raise SystemShapeError(
            f"x must be a floating-point tensor, got dtype {x.dtype}; use x.double()."
        )
    with torch.enable_grad():
        if not x.requires_grad:
            x = x.detach().clone().requires_grad_(True)
        fx = system(x)
        if not isinstance(fx, torch.Tensor) or fx.shape != x.shape:
            got = _describe(fx) if isinstance(fx, torch.Tensor) else type(fx).__name__
            raise SystemShapeError(
                f"The system must map a (batch, dim) = {tuple(x.shape)} tensor to a tensor of "
                f"the same shape, got {got}; return torch.stack([dx1, ..., dxn], dim=-1) "
                "from batched columns x[:, i]."
            )
        if fx.dtype != x.dtype or fx.device != x.device:
            raise SystemShapeError(
                f"The system returned {_describe(fx)} for an input with dtype {x.dtype} on "
                f"{x.device}; convert stored parameters with torch.as_tensor(p, "
                "dtype=x.dtype, device=x.device)."
            )
        v = V(x)
        if not isinstance(v, torch.Tensor) or v.shape != x.shape[:1]:
            got = _describe(v) if isinstance(v, torch.Tensor) else type(v).__name__
            hint = (
                "squeeze the last axis (v[:, 0])"
                if isinstance(v, torch.Tensor) and v.shape == (x.shape[0], 1)
                else "reduce over the state axis only (e.g. .sum(dim=-1))"
            )
            raise SystemShapeError(
                f"V must map a (batch, dim) = {tuple(x.shape)} tensor to shape "
                f"({x.shape[0]},), got {got}; {hint}."
            )
        if v.dtype != x.dtype or v.device != x.device:
            raise SystemShapeError(
                f"V returned {_describe(v)} for an input with dtype {x.dtype} on {x.device}; "
                "convert stored parameters with torch.as_tensor(p, dtype=x.dtype, "
                "device=x.device)."
            )
        if not v.requires_grad:
            raise SystemShapeError(
                "V(x) does not depend on x through autograd (no grad_fn); build V from "
                "differentiable torch operations on x, without .detach(), .numpy() or "
                "torch.no_grad()."
            )
        (grad_v,) = torch.autograd.grad(v.sum(), x, create_graph=create_graph)
        vdot = (grad_v * fx).sum(dim=-1)
    if not create_graph:
        v, vdot, grad_v = v.detach(), vdot.detach(), grad_v.detach()
    if return_grad:
        return v, vdot, grad_v
    return v, vdot
