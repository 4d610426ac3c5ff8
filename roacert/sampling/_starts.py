"""Where chains start: the start rules of one level and the scales they set.

Every chain of a level draws its start from one fixed mixture (:class:`StartLaw`),
so the chains stay independent and identically distributed:

- a *warm* start, with probability ``warm_share`` when the previous level's chain
  states are given: one of them, scaled radially to the level (:func:`warm_points`);
- otherwise a *seeded* start, with probability ``linearization_share``: a direction
  within a random angle of one of the linearisation's most dangerous rays
  (:func:`ranked_seed_rays`), at a uniform radius (:func:`starts_along`);
- otherwise a *uniform* start in the region (:func:`uniform_starts`);
- and, when the level was explored (:mod:`roacert.sampling._explore`), an
  *explored* start with probability ``explore_share``, whatever the draw above:
  one of the exploration's end states at the level.

The step sizes and the dither are in units of the region's radius and of the
spread of the monitored value at fresh starts (:func:`pilot_scales`), computed
from a pilot draw with a fixed seed.
"""

from __future__ import annotations

import math

import numpy as np
import torch

__all__ = ["PILOT_CHAINS", "PILOT_SEED", "StartLaw", "pilot_scales", "ranked_seed_rays",
           "starts_along", "uniform_starts", "warm_points"]

#: Fresh starts of the pilot draw that sets a region's scales (:func:`pilot_scales`)
PILOT_CHAINS = 256
#: Its fixed seed: the scales are a function of the region only
PILOT_SEED = 20260512


def uniform_starts(region, n, generator):
    """``n`` independent start points (whitened) spread over the region."""
    u = torch.randn(n, region.dim, generator=generator, dtype=region.dtype,
                    device=region.device)
    return starts_along(region, u, generator)


def starts_along(region, u, generator):
    """Start points along the (not necessarily unit) whitened directions ``u``.

    Boundary: the crossing of ``V = rho`` along each ray. Sublevel: a point of
    the ray inside the region, at the radius of a uniform draw from the ball.
    """
    n = u.shape[0]
    u = u / torch.linalg.vector_norm(u, dim=1, keepdim=True)
    s = region.radial_crossing(u)
    if region.kind == "sublevel":
        w = torch.rand(n, generator=generator, dtype=region.dtype, device=region.device)
        s = s * w.clamp(min=1e-3) ** (1.0 / region.dim)
    return u * s[:, None]


def ranked_seed_rays(region, n_directions):
    """The ``n_directions`` seed rays with the highest monitored value at the level.

    Parameters
    ----------
    region : Region
    n_directions : int

    Returns
    -------
    rays : torch.Tensor of shape (k, dim)
        Unit whitened directions (:meth:`~roacert._region.Region.seed_values`),
        by decreasing value where they meet the level first.
    """
    D, q = region.seed_values()
    top = torch.topk(q, min(int(n_directions), q.shape[0])).indices
    return D[top]


def warm_points(region, warm_start):
    """Whitened warm-start points scaled to the level, or None.

    Parameters
    ----------
    region : Region
    warm_start : tuple (states, rho_previous) or None
        Chain states (original coordinates, shape ``(m, dim)``) of a run at level
        ``rho_previous``; each is scaled radially by ``sqrt(rho / rho_previous)``.

    Returns
    -------
    y : torch.Tensor of shape (m, dim) or None
    """
    if warm_start is None:
        return None
    states, rho_prev = warm_start
    states = np.asarray(states, dtype=float)
    if states.ndim != 2 or states.shape[1] != region.dim or states.shape[0] == 0:
        raise ValueError(f"warm_start states must have shape (m, {region.dim}), got "
                         f"{states.shape}")
    if not np.isfinite(rho_prev) or rho_prev <= 0:
        raise ValueError(f"warm_start level must be positive, got {rho_prev!r}")
    y = region.to_y(torch.as_tensor(states, dtype=region.dtype, device=region.device))
    return y * math.sqrt(region.rho / float(rho_prev))


class StartLaw:
    """The mixture every chain's start is drawn from at one level.

    Parameters
    ----------
    rays : torch.Tensor of shape (k, dim) or None, default=None
        Seed rays, ranked (:func:`ranked_seed_rays`); the ray ranked ``r`` is drawn
        with weight ``1 / r``. None: no seeded starts.
    linearization_share : float, default=0.0
        Probability of a seeded start among the fresh (not warm) ones.
    spread : float, default=0.0
        Largest angle, in radians, between a seeded start direction and its ray.
    warm : torch.Tensor of shape (m, dim) or None, default=None
        Warm points (:func:`warm_points`), drawn uniformly with replacement.
    warm_share : float, default=0.0
        Probability of a warm start when ``warm`` is given.
    explored : torch.Tensor of shape (m, dim) or None, default=None
        Whitened end states of the level's exploration, drawn uniformly with
        replacement.
    explore_share : float, default=0.0
        Probability of an explored start when ``explored`` is given.
    """

    def __init__(self, rays=None, linearization_share=0.0, spread=0.0, warm=None,
                 warm_share=0.0, explored=None, explore_share=0.0):
        self.rays = rays
        self.linearization_share = linearization_share
        self.spread = spread
        self.warm = warm
        self.warm_share = warm_share
        self.explored = explored
        self.explore_share = explore_share

    def draw(self, region, n, generator):
        """``n`` independent starts from the whole mixture (explored, warm, seeded, uniform)."""
        y = self.fresh(region, n, generator)
        for points, share in ((self.warm, self.warm_share),
                              (self.explored, self.explore_share)):
            if points is None:
                continue
            pick = torch.rand(n, generator=generator, dtype=y.dtype, device=y.device)
            pick = pick < float(share)
            k = int(pick.sum())
            if k:
                idx = torch.randint(points.shape[0], (k,), generator=generator,
                                    device=y.device)
                y[pick] = region.retract(points[idx])
        return y

    def fresh(self, region, n, generator):
        """``n`` independent starts from the mixture of seeded and uniform starts."""
        y = uniform_starts(region, n, generator)
        share = float(self.linearization_share)
        rays = self.rays
        if rays is None or share <= 0:
            return y
        seeded = torch.rand(n, generator=generator, dtype=y.dtype, device=y.device) < share
        k = int(seeded.sum())
        if k:
            # the r-th ranked ray has weight 1 / r: most seeded chains go where the
            # linearisation is most dangerous, and the top few block maxima of a
            # level then come from the same maximum (the order-statistic bound reads
            # their spacing)
            weights = 1.0 / torch.arange(1, rays.shape[0] + 1, dtype=torch.float64,
                                         device=y.device)
            idx = torch.multinomial(weights, k, replacement=True, generator=generator)
            z = torch.randn(k, region.dim, generator=generator, dtype=y.dtype, device=y.device)
            z = z - (z * rays[idx]).sum(dim=1, keepdim=True) * rays[idx]
            z = z / torch.linalg.vector_norm(z, dim=1, keepdim=True).clamp(min=1e-300)
            angle = float(self.spread) * torch.rand(k, 1, generator=generator, dtype=y.dtype,
                                                    device=y.device)
            u = rays[idx] * torch.cos(angle) + z * torch.sin(angle)
            y[seeded] = starts_along(region, u, generator)
        return y


def pilot_scales(region, law, device):
    """The region's radius and the spread of the monitored value at fresh starts.

    Computed from ``PILOT_CHAINS`` fresh starts of ``law`` drawn with the fixed
    seed ``PILOT_SEED`` on ``device``, so they are functions of the region only.

    Parameters
    ----------
    region : Region
    law : StartLaw
    device : str or torch.device

    Returns
    -------
    radius : float
        Median norm of the whitened pilot starts.
    q_scale : float
        Spread (10% to 90% quantiles) of the monitored value at them, or its
        median magnitude when the spread is zero.
    """
    counted = region.n_non_star_rays
    gen = torch.Generator(device=torch.device(device))
    gen.manual_seed(PILOT_SEED)
    y = law.fresh(region, PILOT_CHAINS, gen)
    q = region.evaluate(y, need_grad=False)[0]
    region.n_non_star_rays = counted  # the pilot is not part of the run's geometry
    radius = float(torch.median(torch.linalg.vector_norm(y, dim=1)))
    lo, hi = torch.quantile(q, torch.tensor([0.1, 0.9], dtype=q.dtype, device=q.device))
    q_scale = float(hi - lo)
    if not np.isfinite(q_scale) or q_scale <= 0:
        q_scale = max(float(torch.abs(q).median()), 1e-300)
    return radius, q_scale
