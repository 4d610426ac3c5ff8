"""Exact float64 checks of a region's counterexamples, and the one the core gives.

Whatever the working dtype and evaluation path of a region, a state is reported as
a counterexample only after these re-checks by automatic differentiation of the
user's ``f`` and ``V`` in float64 (:func:`~roacert.lyapunov.lie_derivative`).
"""

from __future__ import annotations

import math

import numpy as np
import torch

from roacert._region._dtype import float_tensor
from roacert.exceptions import RoacertError
from roacert.lyapunov import lie_derivative

__all__ = ["CORE_RATE_RTOL", "core_counterexample", "monitored_at", "verify_counterexample"]

# core_rate is "positive" for a refutation only above this share of the largest
# magnitude of the pencil's eigenvalues (rounding of the eigensolver is ~1e-15 dim)
CORE_RATE_RTOL = 1e-8


def verify_counterexample(region, y):
    """The state of whitened point ``y`` if it is a counterexample in float64, else None.

    Checks ``V(x) <= rho``, ``V(x) > 0`` and ``Vdot(x) >= 0``; the point is shrunk by a
    relative 1e-12, then 1e-9, if it lies a rounding error outside the level set.
    """
    T64 = region.T.to(dtype=torch.float64)
    x = (y.detach().to(dtype=torch.float64) @ T64.T).reshape(1, -1)
    for shrink in (1.0, 1.0 - 1e-12, 1.0 - 1e-9):
        xs = x * shrink
        v, vdot = lie_derivative(region.system, region.V, xs.detach())
        v, vdot = float(v[0].detach()), float(vdot[0].detach())
        if 0 < v <= region.rho and vdot >= 0 and math.isfinite(vdot):
            return xs[0].detach().cpu().numpy()
    return None


def monitored_at(region, x):
    """The monitored quantity of ``region`` at one state ``x`` (original coordinates), float64."""
    xs = torch.as_tensor(np.asarray(x, dtype=float), dtype=torch.float64,
                         device=region.device).reshape(1, -1)
    v, vdot = lie_derivative(region.system, region.V, xs)
    v, vdot = float(v[0].detach()), float(vdot[0].detach())
    return vdot / v if region.kind == "sublevel" else vdot


def core_counterexample(region, max_halvings=30):
    """A float64 counterexample along the region's core direction, or None.

    Only when ``core_rate > CORE_RATE_RTOL * core_scale``: points ``t u`` with ``t``
    halved from the level's crossing ``max_halvings`` times, on both signs of the
    direction, are checked by :func:`verify_counterexample`; the first whose
    monitored value is also at least half of ``core_rate`` is returned.
    """
    if region.core_rate is None or not region.core_rate > CORE_RATE_RTOL * region._core_scale:
        return None
    u = float_tensor(region._core_direction, region.dtype, region.device)[None]
    for sign in (1.0, -1.0):
        try:
            t = float(region.radial_crossing(sign * u)[0])
        except RoacertError:
            continue
        if not (math.isfinite(t) and t > 0):
            continue
        for k in range(max_halvings + 1):
            x = verify_counterexample(region, sign * u[0] * (t * 0.5 ** k))
            if x is not None and monitored_at(region, x) >= 0.5 * region.core_rate:
                return x
    return None
