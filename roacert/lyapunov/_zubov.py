"""Training data for Zubov-type candidates: simulated labels, default domain, losses.

``W = tanh(alpha V)`` in ``[0, 1)`` solves Zubov's equation
``grad W . f = -alpha |x|^2 (1 - W^2)`` exactly when ``V`` is the cost to go
``J(x) = int_0^inf |x(t)|^2 dt``: ``Vdot = -|x|^2``. ``J`` is finite exactly on
the region of attraction and tends to infinity at its boundary, so the level
sets of ``W`` near 1 approach that boundary.
"""

from __future__ import annotations

import numpy as np
import torch

__all__ = ["simulate_cost", "default_domain", "sample_box", "zubov_losses"]

# a state with |x| below this share of the domain's size at the end has converged
_CONVERGED_SHARE = 1e-3
# a state with |x| above this multiple of the domain's size has left for good
_ESCAPED_FACTOR = 20.0


def simulate_cost(system, X, t_end=20.0, dt=0.02, scale=1.0):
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
            idx = alive.nonzero().squeeze(1)
            alive[idx[out]] = False
        converged = alive & (x.norm(dim=1) < _CONVERGED_SHARE * scale)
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


def zubov_losses(V, system, X, w_target, alpha, decrease_mask, margin, n_labelled=None):
    """The three training terms on states ``X``.

    ``fit``: mean squared error of ``W = tanh(alpha V)`` to the simulated target
    ``w_target`` on the first ``n_labelled`` states (all by default);
    ``zubov``: mean squared residual of ``grad W . f + alpha |x|^2 (1 - W^2)``;
    ``decrease``: mean squared violation of ``Vdot <= -margin |x|^2`` on the states
    of ``decrease_mask`` (those that should lie in the certified set).
    """
    Xg = X.detach().requires_grad_(True)
    v = V(Xg)
    vdot = _lie(v, Xg, system)
    W = torch.tanh(alpha * v)
    r2 = (X * X).sum(1)
    n = len(X) if n_labelled is None else int(n_labelled)
    fit = ((W[:n] - w_target[:n]) ** 2).mean()
    zub = ((alpha * (1.0 - W * W) * (vdot + r2)) ** 2).mean()
    if decrease_mask.any():
        viol = torch.relu(vdot[decrease_mask] + margin * r2[decrease_mask])
        dec = (viol ** 2 / (r2[decrease_mask] + 1e-3)).mean()
    else:
        dec = torch.zeros((), dtype=X.dtype)
    return fit, zub, dec, v.detach(), vdot.detach()


def _lie(v, X, system):
    (g,) = torch.autograd.grad(v.sum(), X, create_graph=True)
    return (g * system(X.detach())).sum(1)
