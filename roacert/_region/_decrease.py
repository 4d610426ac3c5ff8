"""The decrease a certificate monitors: a Lie derivative or a one-step difference, with margin.

For a vector field ``f`` the decrease of ``V`` is its Lie derivative
``D(x) = grad V(x) . f(x)``; for a map ``F`` (:func:`~roacert.systems.is_discrete`)
it is the one-step difference ``D(x) = V(F(x)) - V(x)``. The monitored numerator is
``D(x) + kappa V(x)``: its ratio to ``V`` is ``q + kappa`` with ``q = D / V``, and a
level is certified when that stays negative (:doc:`/certificate`). With
``kappa = 0`` the numerator is ``D`` itself, computed exactly as before any margin.
"""

from __future__ import annotations

import torch

from roacert.exceptions import SystemShapeError
from roacert.lyapunov import lie_derivative

__all__ = ["decrease", "decrease_form", "decrease_label", "condition_label"]


def decrease(system, V, x, *, discrete=False, kappa=0.0, need_grad=False):
    """``V``, the monitored numerator ``D + kappa V`` and their gradients at states ``x``.

    Parameters
    ----------
    system : callable with attribute ``dim``
        Vector field ``f`` or, with ``discrete``, map ``F``.
    V : callable
    x : torch.Tensor of shape (batch, dim)
        A leaf that requires grad when ``need_grad`` (the gradients are taken
        with respect to it).
    discrete : bool, default=False
        ``D = V(F(x)) - V(x)`` instead of the Lie derivative.
    kappa : float, default=0.0
        Margin added as ``kappa V``.
    need_grad : bool, default=False
        Also the gradient of the numerator.

    Returns
    -------
    v, numerator : torch.Tensor of shape (batch,)
    grad_v : torch.Tensor of shape (batch, dim)
    grad_numerator : torch.Tensor of shape (batch, dim) or None
        None without ``need_grad``. Every result is detached.
    """
    with torch.enable_grad():
        if not x.requires_grad:
            x = x.detach().clone().requires_grad_(True)
        if discrete:
            v, num, grad_v, g_num = _one_step(system, V, x, need_grad)
        else:
            v, num, grad_v = lie_derivative(system, V, x, create_graph=need_grad,
                                            return_grad=True)
            g_num = torch.autograd.grad(num.sum(), x)[0] if need_grad else None
    v, num, grad_v = v.detach(), num.detach(), grad_v.detach()
    if kappa:
        num = num + kappa * v
        if g_num is not None:
            g_num = g_num + kappa * grad_v
    return v, num, grad_v, g_num


def decrease_form(M, P, discrete=False, kappa=0.0):
    """The form ``W`` of the monitored numerator ``x^T W x`` for ``f = M x`` (or ``F``).

    ``M^T P + P M`` (the Lie derivative) or ``M^T P M - P`` (the one-step difference
    of a map), plus ``kappa P``; symmetric when ``P`` is.
    """
    if discrete:
        W = M.T @ P @ M - P
    else:
        G = M.T @ P
        W = G + G.T  # M^T P + P M, the form of Vdot
    return W + kappa * P if kappa else W


def _one_step(system, V, x, need_grad):
    """``(V, V(F(x)) - V, grad V, grad of the difference or None)`` at a leaf ``x``."""
    fx = system(x)
    if not isinstance(fx, torch.Tensor) or fx.shape != x.shape or fx.dtype != x.dtype:
        got = (f"{tuple(fx.shape)} {fx.dtype}" if isinstance(fx, torch.Tensor)
               else type(fx).__name__)
        raise SystemShapeError(
            f"The map must send a {tuple(x.shape)} {x.dtype} tensor of states to a "
            f"tensor of the same shape and dtype, got {got}.")
    v, v_next = V(x), V(fx)
    for out in (v, v_next):
        if not isinstance(out, torch.Tensor) or out.shape != x.shape[:1]:
            got = tuple(out.shape) if isinstance(out, torch.Tensor) else type(out).__name__
            raise SystemShapeError(
                f"V must map a (batch, dim) = {tuple(x.shape)} tensor to shape "
                f"({x.shape[0]},), got {got}.")
    if not v.requires_grad:
        raise SystemShapeError(
            "V(x) does not depend on x through autograd (no grad_fn); build V from "
            "differentiable torch operations on x.")
    (grad_v,) = torch.autograd.grad(v.sum(), x, retain_graph=need_grad)
    g_num = None
    if need_grad:
        (g_next,) = torch.autograd.grad(v_next.sum(), x) if v_next.requires_grad else (
            torch.zeros_like(x),)
        g_num = g_next - grad_v
    return v, v_next - v, grad_v, g_num


def decrease_label(discrete, kappa=0.0):
    """The monitored ratio in words, e.g. ``"Vdot / V"``, ``"(V(F(x)) - V(x)) / V + kappa"``."""
    base = "(V(F(x)) - V(x)) / V" if discrete else "Vdot / V"
    return base + (f" + kappa (kappa = {kappa:g})" if kappa else "")


def condition_label(discrete, kappa=0.0):
    """The decrease condition that a counterexample violates, in words."""
    if discrete:
        return (f"V(F(x)) - V(x) >= -kappa V(x) (kappa = {kappa:g})" if kappa
                else "V(F(x)) >= V(x)")
    return f"Vdot >= -kappa V (kappa = {kappa:g})" if kappa else "Vdot >= 0"
