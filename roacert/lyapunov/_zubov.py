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

from roacert.systems._discrete import explicit_step

__all__ = ["simulate_cost", "backward_samples", "default_domain", "sample_box", "level_losses"]

# a state with |x| below this share of the domain's size at the end has converged
_CONVERGED_SHARE = 1e-3
# a state with |x| above this multiple of the domain's size has left for good
_ESCAPED_FACTOR = 20.0
# floor of the logarithms of the fit term (V and J / j0 near the origin)
_LOG_FLOOR = 1e-3
# backward trajectories record their state every _BACKWARD_EVERY steps
_BACKWARD_EVERY = 5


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
            xn = explicit_step(system, xa, dt, "rk4")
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


def backward_samples(system, X, cost, j_max, low, high, t_end=30.0, dt=0.02):
    """States along trajectories integrated backward in time, with their cost to go.

    Backward in time a trajectory of the region of attraction runs out towards
    the region's boundary, where ``J`` grows without bound: its states are
    labelled data where states uniform in the domain are scarce. The
    trajectories start from the labelled states ``X`` (converging, with cost to
    go ``cost``) and run backward with RK4 (step ``dt``, at most ``t_end``); each
    records its state every 5 steps until it leaves the box ``[low, high]``, its
    cost ``J = cost + int |x|^2 dt`` passes ``j_max``, or it stops being finite.
    Starting from states spread over the region (not from a small ball about the
    origin, whose backward trajectories leave along the fastest direction of a
    node) the trajectories reach every part of the boundary.

    Returns
    -------
    X : torch.Tensor of shape (m, dim)
    cost : torch.Tensor of shape (m,)
        ``J`` at each state (up to the integration error of both simulations).
    """
    x, cost = X.detach().clone(), cost.detach().clone()
    alive = torch.isfinite(cost) & (cost <= j_max)
    states, costs = [], []
    with torch.no_grad():
        for k in range(int(np.ceil(t_end / dt))):
            if not alive.any():
                break
            xa = x[alive]
            xn = explicit_step(system, xa, -dt, "rk4")
            idx = alive.nonzero().squeeze(1)
            cost[idx] += 0.5 * dt * ((xa * xa).sum(1) + (xn * xn).sum(1))
            x[idx] = xn
            alive[idx] = (torch.isfinite(xn).all(1) & ((xn >= low) & (xn <= high)).all(1)
                          & (cost[idx] <= j_max))
            if k % _BACKWARD_EVERY == _BACKWARD_EVERY - 1:
                states.append(x[alive])
                costs.append(cost[alive])
    if not states:
        return X[:0], cost[:0]
    return torch.cat(states), torch.cat(costs)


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


def level_losses(V, X, fx, j_target, out_mask, dec_mask, j0, margin, v_out):
    """The four training terms on states ``X``, for the normalised cost ``J / j0``.

    ``fx`` is ``f(X)``, in the precision of ``V``'s weights like ``X``.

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
    (g,) = torch.autograd.grad(v.sum(), Xg, create_graph=True)
    vdot = (g * fx).sum(1)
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
