"""Training data for Zubov-type candidates: simulated labels, default domain, losses.

The cost to go ``J(x) = int_0^inf |x(t)|^2 dt`` is finite exactly on the region
of attraction and tends to infinity at its boundary; it solves
``Jdot = -|x|^2``, a form of Zubov's equation (``W = 1 - exp(-J)`` solves
``Wdot = -|x|^2 (1 - W)``). A candidate trained towards ``J / j0`` has its level
1 near the level ``j0`` of ``J``, close to the boundary for a large ``j0``.
"""

from __future__ import annotations

import numpy as np
import torch

__all__ = ["simulate_cost", "default_domain", "sample_box", "level_losses", "lie_derivative"]

# a state with |x| below this share of the domain's size at the end has converged
_CONVERGED_SHARE = 1e-3
# a state with |x| above this multiple of the domain's size has left for good
_ESCAPED_FACTOR = 20.0
# floor of the logarithms of the fit term (V and J / j0 near the origin)
_LOG_FLOOR = 1e-3


def simulate_cost(system, X, t_end=20.0, dt=0.02, scale=1.0, box=None):
    """Integrate ``x' = f(x)`` with RK4 and accumulate ``J = int |x|^2 dt``.

    Parameters
    ----------
    system : callable
        Maps a ``(batch, dim)`` tensor to ``(batch, dim)``.
    X : torch.Tensor of shape (n, dim)
    t_end, dt : float
        Horizon and step.
    scale : float
        Size of the domain: a state converged when ``|x(t_end)| < 1e-3 scale``,
        escaped once ``|x| > 20 scale`` (then frozen).
    box : tuple of two tensors of shape (dim,) or None, default=None
        Lower and upper corners: a state whose trajectory leaves this box has
        not converged (its trajectory is stopped there).

    Returns
    -------
    converged : torch.Tensor of shape (n,), bool
    cost : torch.Tensor of shape (n,)
        ``J`` up to ``t_end`` (``inf`` for states that did not converge).
    """
    x = X.detach().clone()
    cost = torch.zeros(len(x), dtype=x.dtype, device=x.device)
    alive = torch.ones(len(x), dtype=torch.bool, device=x.device)
    big = _ESCAPED_FACTOR * scale
    with torch.no_grad():
        for _ in range(int(np.ceil(t_end / dt))):
            xa = x[alive]
            if not len(xa):
                break
            k1 = system(xa)
            k2 = system(xa + 0.5 * dt * k1)
            k3 = system(xa + 0.5 * dt * k2)
            k4 = system(xa + dt * k3)
            xn = xa + dt / 6.0 * (k1 + 2.0 * k2 + 2.0 * k3 + k4)
            cost[alive] += 0.5 * dt * ((xa * xa).sum(1) + (xn * xn).sum(1))
            x[alive] = xn
            out = ~torch.isfinite(xn).all(1) | (xn.norm(dim=1) > big)
            if box is not None:
                out |= ((xn < box[0]) | (xn > box[1])).any(1)
            idx = alive.nonzero().squeeze(1)
            alive[idx[out]] = False
        converged = alive & (x.norm(dim=1) < _CONVERGED_SHARE * scale)
        if box is not None:
            converged &= ((X >= box[0]) & (X <= box[1])).all(1)
    cost = torch.where(converged, cost, torch.full_like(cost, float("inf")))
    return converged, cost


def sample_box(low, high, n, generator, dtype=torch.float64):
    """``n`` states uniform in the box ``[low, high]`` (tensors of shape (dim,))."""
    u = torch.rand(n, len(low), generator=generator, dtype=dtype).to(low.device)
    return low + u * (high - low)


def default_domain(system, generator, n=4000, start=1.0, max_doublings=6, margin=1.25,
                   t_end=20.0, dt=0.02, dtype=torch.float64):
    """Box from simulation: grown until the converging states stay inside it.

    Starting from ``[-start, start]^dim``, states uniform in the box are
    simulated; while the bounding box of those that converge reaches within 10%
    of the box's edge (the region of attraction may extend beyond it), the box
    is doubled, at most ``max_doublings`` times. The domain is the bounding box of
    the converging states of the last box, grown by ``margin`` about its centre.

    Returns
    -------
    low, high : torch.Tensor of shape (dim,)
    """
    dim = int(system.dim)
    half = float(start)
    for _ in range(max_doublings + 1):
        low = torch.full((dim,), -half, dtype=dtype)
        high = -low
        X = sample_box(low, high, n, generator, dtype)
        conv, _ = simulate_cost(system, X, t_end=t_end, dt=dt, scale=half)
        if not conv.any():
            raise ValueError("no simulated state converged to the origin: pass a domain")
        lo, hi = X[conv].min(0).values, X[conv].max(0).values
        if bool(((lo > 0.9 * low) & (hi < 0.9 * high)).all()):
            break
        half *= 2.0
    centre, width = 0.5 * (lo + hi), 0.5 * (hi - lo) * margin
    return centre - width, centre + width


def level_losses(V, system, X, j_target, out_mask, dec_mask, j0, margin, v_out):
    """The four training terms on states ``X``, for the normalised cost ``J / j0``.

    ``fit``: mean squared error of ``log(V + c)`` to ``log(J / j0 + c)`` on the
    states with a finite ``j_target`` (``c = 1e-3``: relative error, so that the
    level sets near the boundary, where ``J`` is large, weigh as much as those
    inside); ``outside``: mean squared shortfall of ``log V`` below ``log v_out``
    on the states of ``out_mask`` (not converging, or outside the domain);
    ``zubov``: mean squared relative residual ``j0 Vdot / |x|^2 + 1`` of
    ``Vdot = -|x|^2 / j0`` (the equation ``J / j0`` solves) on the states of
    ``dec_mask``; ``decrease``: mean squared violation of
    ``j0 Vdot / |x|^2 <= -margin`` on the same states.
    """
    Xg = X.detach().requires_grad_(True)
    v = V(Xg)
    vdot = _lie(v, Xg, system)
    r2 = (X * X).sum(1) + 1e-12
    zero = torch.zeros((), dtype=X.dtype, device=X.device)
    finite = torch.isfinite(j_target)
    fit = ((torch.log(v[finite] + _LOG_FLOOR) - torch.log(j_target[finite] + _LOG_FLOOR))
           ** 2).mean() if finite.any() else zero
    out = (torch.relu(np.log(v_out) - torch.log(v[out_mask] + _LOG_FLOOR)) ** 2).mean() \
        if out_mask.any() else zero
    if dec_mask.any():
        rel = j0 * vdot[dec_mask] / r2[dec_mask]
        zub = ((rel + 1.0) ** 2).mean()
        dec = (torch.relu(rel + margin) ** 2).mean()
    else:
        zub = dec = zero
    return fit, out, zub, dec, v.detach(), vdot.detach()


def lie_derivative(V, system, X):
    """``V(X)`` and ``Vdot(X)`` (detached tensors), by autograd."""
    Xg = X.detach().requires_grad_(True)
    v = V(Xg)
    (g,) = torch.autograd.grad(v.sum(), Xg)
    return v.detach(), (g * system(X.detach())).sum(1).detach()


def _lie(v, X, system):
    (g,) = torch.autograd.grad(v.sum(), X, create_graph=True)
    return (g * system(X.detach())).sum(1)
