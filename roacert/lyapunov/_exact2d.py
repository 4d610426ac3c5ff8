"""Reference (grid-exact) largest certified level of a 2-D candidate."""

from __future__ import annotations

import numpy as np
import torch

from roacert.exceptions import NonFiniteValueError, SystemShapeError, UnboundedLevelSetError
from roacert.lyapunov._lie import lie_derivative

__all__ = ["exact_level_2d"]


def exact_level_2d(system, V, r_max=4.0, n_r=2000, n_theta=2000, chunk=500_000):
    """Largest level ``rho*`` with ``Vdot < 0`` on ``{V <= rho*}``, on a polar grid.

    On the grid ``x = r (cos t, sin t)``, ``r`` in ``(0, r_max]`` (``n_r``
    radii), ``t`` in ``[0, 2 pi)`` (``n_theta`` angles), in float64:

    * ``rho*`` is the minimum of ``V`` over the states where ``Vdot >= 0``.
      Along each ray the first sign change of ``Vdot`` is located by linear
      interpolation between neighbouring radii, and ``V`` interpolated there
      joins the minimum, so the error is second order in the radial step.
    * The area of the origin's component of ``{V <= rho*}`` is
      ``1/2 \\int r_c(t)^2 dt`` where ``r_c(t)`` is the first (interpolated)
      radius with ``V = rho*`` on the ray at angle ``t``. This treats the
      component as star-shaped about the origin.

    Parameters
    ----------
    system : callable with ``dim == 2``
    V : callable
        Candidate, ``(batch, 2) -> (batch,)``.
    r_max : float, default=4.0
        Outer radius of the grid; it must contain ``{V <= rho*}``.
    n_r : int, default=2000
    n_theta : int, default=2000
    chunk : int, default=500000
        Grid points evaluated per autograd pass.

    Returns
    -------
    rho_star : float
        ``inf`` if ``Vdot < 0`` on the whole grid (the grid does not bound
        ``rho*``; increase ``r_max``).
    area : float
        Area of ``{V <= rho*}`` (``inf`` with ``rho_star``).

    Raises
    ------
    UnboundedLevelSetError
        If some ray leaves the grid before ``V`` reaches ``rho*``.
    NonFiniteValueError
        If ``V`` or ``Vdot`` is not finite somewhere on the grid.

    Notes
    -----
    This is a dense-grid reference for tests and benchmarks in two
    dimensions, not a proof: a violation between grid points can be missed.
    With ``V`` the linearization quadratic of the reversed Van der Pol
    oscillator (``mu = 1``) it returns ``rho* = 2.3045`` and area ``6.4754``.
    """
    if getattr(system, "dim", 2) != 2:
        raise SystemShapeError(f"exact_level_2d needs a 2-D system, got dim = {system.dim}.")
    r = np.linspace(r_max / n_r, r_max, int(n_r))
    theta = np.linspace(0.0, 2.0 * np.pi, int(n_theta), endpoint=False)
    R, T = np.meshgrid(r, theta)  # (n_theta, n_r): one row per ray
    X = np.stack((R * np.cos(T), R * np.sin(T)), axis=-1).reshape(-1, 2)
    v = np.empty(X.shape[0])
    vdot = np.empty(X.shape[0])
    for start in range(0, X.shape[0], chunk):
        xb = torch.as_tensor(X[start : start + chunk], dtype=torch.float64)
        vb, vdb = lie_derivative(system, V, xb)
        v[start : start + chunk] = vb.detach().cpu().numpy()
        vdot[start : start + chunk] = vdb.detach().cpu().numpy()
    finite = np.isfinite(v) & np.isfinite(vdot)
    if not finite.all():
        xb = X[np.flatnonzero(~finite)[0]]
        raise NonFiniteValueError(
            f"V or Vdot is not finite at x = {np.array2string(xb, precision=4)} on the "
            f"grid: a NaN cannot be read as a decrease; lower r_max = {r_max}.")
    v = v.reshape(R.shape)
    vdot = vdot.reshape(R.shape)

    bad = vdot >= 0
    if not bad.any():
        return float("inf"), float("inf")
    rho = float(v[bad].min())
    # First sign change of Vdot along each ray, refined by linear interpolation.
    first = np.argmax(bad, axis=1)
    rays = np.flatnonzero(bad.any(axis=1) & (first > 0))
    if rays.size:
        k = first[rays]
        d0, d1 = vdot[rays, k - 1], vdot[rays, k]
        w = d0 / (d0 - d1)  # d0 < 0 <= d1, so w in (0, 1]
        v_cross = v[rays, k - 1] + w * (v[rays, k] - v[rays, k - 1])
        rho = min(rho, float(v_cross.min()))

    # Area of {V <= rho}: first radius where V reaches rho, per ray.
    above = v >= rho
    if not above.any(axis=1).all():
        t_bad = theta[np.flatnonzero(~above.any(axis=1))[0]]
        raise UnboundedLevelSetError(
            f"On the ray at angle {t_bad:.4f} rad, V stays below rho* = {rho:.6g} up to "
            f"r_max = {r_max}; increase r_max (or V is not radially unbounded there)."
        )
    j = np.argmax(above, axis=1)
    rows = np.arange(R.shape[0])
    r_hi = r[j]
    v_hi = v[rows, j]
    r_lo = np.where(j > 0, r[np.maximum(j - 1, 0)], 0.0)
    v_lo = np.where(j > 0, v[rows, np.maximum(j - 1, 0)], 0.0)  # V(0) = 0
    w = np.clip((rho - v_lo) / np.where(v_hi > v_lo, v_hi - v_lo, 1.0), 0.0, 1.0)
    r_c = r_lo + w * (r_hi - r_lo)
    area = 0.5 * np.mean(r_c**2) * 2.0 * np.pi
    return rho, float(area)
