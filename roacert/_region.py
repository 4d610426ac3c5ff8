"""Geometry of the searched region: the monitored quantity, starts, projection, retraction.

A :class:`Region` is what the sampler explores at one level ``rho``. It knows the
system and the candidate, nothing about statistics. Two formulations exist:

``"sublevel"`` (default, sound)
    The region is the star-shaped component ``{0 < V(x) <= rho}`` and the monitored
    quantity is the *decay ratio* ``q(x) = Vdot(x) / V(x)``. ``sup q < 0`` on the
    region is equivalent to ``Vdot < 0`` on ``{0 < V <= rho}`` (the Lyapunov
    decrease condition on the whole set) and, because the region grows with
    ``rho``, ``sup q`` is non-decreasing in ``rho``: bisection on ``rho`` is sound.
``"boundary"`` (the paper's, kept for reproduction)
    The region is the level set ``{V(x) = rho}`` and the monitored quantity is
    ``q(x) = Vdot(x)``. Negativity there proves invariance of the sublevel set but
    not decrease inside it, and the boundary maximum is not monotone in ``rho``.

Sampling happens in *whitened* coordinates ``y`` with ``x = y @ T.T``, where
``T = L^{-T}`` and ``L L^T`` is the Hessian of ``V`` at the origin divided by two,
so that ``V(x) ~ |y|^2`` near the origin and level sets look like spheres. This is a
fixed linear change of variables: it changes how fast chains move, not what they
search.

The region is assumed star-shaped with respect to the origin: along each ray the
first crossing of ``V = rho`` bounds the region. Along each start ray the value of
``V`` is checked to increase up to the crossing; a violation is counted in
:attr:`Region.n_non_star_rays`.
"""

from __future__ import annotations

import math

import numpy as np
import torch

from roacert.exceptions import (
    NonFiniteValueError,
    NotPositiveDefiniteError,
    UnboundedLevelSetError,
)
from roacert.lyapunov import lie_derivative

__all__ = ["Region", "REGION_KINDS", "preconditioner", "resolve_dtype"]

REGION_KINDS = ("sublevel", "boundary")

# Sublevel chains are kept at V >= _FLOOR * rho so that q = Vdot / V stays well
# conditioned; the excluded core {V < _FLOOR * rho} is covered by the limit of q at
# the origin, which the chains approach from outside (documented in Notes of
# ROACertifier).
_FLOOR = 1e-6


def resolve_dtype(dtype):
    """Return a torch floating dtype from a string or dtype."""
    if isinstance(dtype, torch.dtype):
        return dtype
    table = {"float64": torch.float64, "double": torch.float64, "float32": torch.float32,
             "float": torch.float32}
    try:
        return table[str(dtype)]
    except KeyError:
        raise ValueError(f"dtype must be 'float64' or 'float32', got {dtype!r}") from None


def _hessian_at_origin(V, dim):
    """Hessian of V at the origin (numpy, float64), or None if unavailable."""
    method = getattr(V, "hessian_at_origin", None)
    if callable(method):
        return np.asarray(method(), dtype=float)
    if dim > 256:
        return None
    zero = torch.zeros(dim, dtype=torch.float64)

    def scalar(x):
        return V(x.unsqueeze(0)).reshape(())

    try:
        H = torch.autograd.functional.hessian(scalar, zero)
    except Exception:  # a candidate that is not twice differentiable at 0
        return None
    return H.detach().numpy()


def preconditioner(V, dim):
    """Whitening matrix ``T`` (numpy, float64) with ``x = T @ y``.

    ``T = L^{-T}`` where ``L L^T = H / 2`` and ``H`` is the Hessian of ``V`` at the
    origin. The identity is returned when the Hessian is not available or not
    positive definite (then ``V`` is not locally quadratic and whitening does not
    apply).
    """
    H = _hessian_at_origin(V, dim)
    if H is None or not np.all(np.isfinite(H)):
        return np.eye(dim)
    P = 0.5 * (H + H.T) / 2.0
    try:
        L = np.linalg.cholesky(P)
    except np.linalg.LinAlgError:
        return np.eye(dim)
    return np.linalg.inv(L).T


class Region:
    """The searched set at one level and its monitored quantity.

    Parameters
    ----------
    system : callable
        Vector field with an int attribute ``dim``.
    V : callable
        Lyapunov candidate, ``(batch, dim) -> (batch,)``.
    rho : float
        Level.
    kind : {"sublevel", "boundary"}
        Formulation, see the module docstring.
    transform : ndarray of shape (dim, dim), optional
        Whitening matrix ``T`` (``x = y @ T.T``); identity if None.
    dtype : torch.dtype
    device : str or torch.device
    """

    def __init__(self, system, V, rho, kind="sublevel", transform=None,
                 dtype=torch.float64, device="cpu"):
        if kind not in REGION_KINDS:
            raise ValueError(f"region must be one of {REGION_KINDS}, got {kind!r}")
        self.system = system
        self.V = V
        self.rho = float(rho)
        self.kind = kind
        self.dim = int(system.dim)
        self.dtype = dtype
        self.device = torch.device(device)
        T = np.eye(self.dim) if transform is None else np.asarray(transform, dtype=float)
        self.T = torch.as_tensor(T, dtype=dtype, device=self.device)
        self.n_non_star_rays = 0

    # ------------------------------------------------------------------ geometry
    @property
    def manifold_dim(self):
        """Dimension of the searched set (``dim`` for sublevel, ``dim - 1`` for boundary)."""
        return self.dim if self.kind == "sublevel" else self.dim - 1

    def to_x(self, y):
        """Map whitened coordinates to states."""
        return y @ self.T.T

    def value(self, y):
        """``V`` at whitened points (no graph)."""
        with torch.no_grad():
            v = self.V(self.to_x(y))
        return v

    def _v_and_grad(self, y):
        y = y.detach().requires_grad_(True)
        v = self.V(self.to_x(y))
        (g,) = torch.autograd.grad(v.sum(), y)
        return v.detach(), g

    def evaluate(self, y, need_grad=True):
        """Monitored quantity at whitened points.

        Returns
        -------
        q : tensor of shape (batch,)
            ``Vdot / V`` (sublevel) or ``Vdot`` (boundary).
        grad : tensor of shape (batch, dim) or None
            Gradient of ``q`` with respect to ``y``.
        v : tensor of shape (batch,)
            ``V`` at the points.
        normal : tensor of shape (batch, dim) or None
            Unit outward normal ``grad_y V / |grad_y V|`` of the level set through
            each point (used by :meth:`project`).
        """
        y = y.detach().requires_grad_(True)
        with torch.enable_grad():
            x = self.to_x(y)
            v, vdot, grad_v = lie_derivative(self.system, self.V, x, create_graph=need_grad,
                                             return_grad=True)
            q = vdot / v if self.kind == "sublevel" else vdot
            grad = normal = None
            if need_grad:
                (grad,) = torch.autograd.grad(q.sum(), y)
                grad = grad.detach()
                g_y = grad_v.detach() @ self.T
                normal = g_y / torch.linalg.vector_norm(g_y, dim=1, keepdim=True).clamp(
                    min=torch.finfo(self.dtype).tiny)
        q = q.detach()
        v = v.detach()
        if not torch.all(torch.isfinite(q)):
            bad = int(torch.nonzero(~torch.isfinite(q))[0, 0])
            xb = self.to_x(y.detach()[bad]).cpu().numpy()
            raise NonFiniteValueError(
                f"V or its Lie derivative is not finite at x = {np.array2string(xb, precision=4)}"
                f" (V = {float(v[bad]):.4g}, Vdot = {float(vdot[bad]):.4g}); check that f and V"
                " are finite on the level set and that V > 0 away from the origin."
            )
        return q, grad, v, normal

    def radial_crossing(self, u, n_march=48, max_doublings=40):
        """Distance ``s`` along unit whitened directions ``u`` to the first ``V = rho``.

        Marches along each ray on a grid, finds the first sign change of
        ``V(s u) - rho`` and refines it by bisection. Raises
        :class:`~roacert.exceptions.UnboundedLevelSetError` when ``V`` stays below
        ``rho`` along a ray however far it is followed.
        """
        rho = self.rho
        n = u.shape[0]
        with torch.no_grad():
            v1 = self.V(self.to_x(u))
            if torch.any(v1 <= 0) or not torch.all(torch.isfinite(v1)):
                bad = int(torch.nonzero(~(v1 > 0))[0, 0])
                xb = self.to_x(u[bad]).cpu().numpy()
                raise NotPositiveDefiniteError(
                    f"V(x) = {float(v1[bad]):.4g} <= 0 at x = {np.array2string(xb, precision=4)}:"
                    " the candidate must be positive away from the origin."
                )
            # locally quadratic guess, then enlarge until every ray has crossed
            s_hi = torch.sqrt(rho / v1) * 2.0
            for _ in range(max_doublings):
                v_hi = self.V(self.to_x(u * s_hi[:, None]))
                crossed = v_hi >= rho
                if torch.all(crossed):
                    break
                s_hi = torch.where(crossed, s_hi, s_hi * 2.0)
            else:
                bad = int(torch.nonzero(~crossed)[0, 0])
                xb = self.to_x(u[bad] * s_hi[bad]).cpu().numpy()
                raise UnboundedLevelSetError(
                    f"V stays below rho = {rho:.6g} along a ray out to x = "
                    f"{np.array2string(xb, precision=3)}: the level set is not bounded. Use a"
                    " radially unbounded candidate or a smaller level."
                )
            # first crossing on a grid along each ray
            grid = torch.linspace(0.0, 1.0, n_march + 1, dtype=self.dtype,
                                  device=self.device)[1:]
            s_grid = s_hi[:, None] * grid[None, :]
            pts = u[:, None, :] * s_grid[:, :, None]
            vg = self.V(self.to_x(pts.reshape(-1, self.dim))).reshape(n, n_march)
            above = vg >= rho
            first = torch.argmax(above.to(torch.int8), dim=1)
            lo = torch.where(first > 0, s_grid.gather(1, (first - 1).clamp(min=0)[:, None])[:, 0],
                             torch.zeros_like(s_hi))
            hi = s_grid.gather(1, first[:, None])[:, 0]
            # non-monotone before the crossing: V decreases somewhere on the grid
            before = torch.arange(n_march, device=self.device)[None, :] < first[:, None]
            dv = torch.diff(vg, dim=1)
            self.n_non_star_rays += int(torch.sum(torch.any((dv < 0) & before[:, 1:], dim=1)))
            for _ in range(60):
                mid = 0.5 * (lo + hi)
                vm = self.V(self.to_x(u * mid[:, None]))
                up = vm >= rho
                hi = torch.where(up, mid, hi)
                lo = torch.where(up, lo, mid)
                if torch.max((hi - lo) / hi) < 1e-13:
                    break
        return lo

    def starts(self, n, generator):
        """``n`` independent start points (whitened) spread over the region."""
        u = torch.randn(n, self.dim, generator=generator, dtype=self.dtype, device=self.device)
        u = u / torch.linalg.vector_norm(u, dim=1, keepdim=True)
        s = self.radial_crossing(u)
        if self.kind == "sublevel":
            w = torch.rand(n, generator=generator, dtype=self.dtype, device=self.device)
            s = s * w.clamp(min=1e-3) ** (1.0 / self.dim)
        return u * s[:, None]

    def retract(self, y, n_newton=30):
        """Map points back into the region (radial safeguarded Newton on ``V = rho``).

        Boundary: every point is moved along its ray onto ``{V = rho}``. Sublevel:
        points outside are moved onto the boundary, points too close to the origin
        are pushed out to ``V = _FLOOR * rho``.
        """
        rho = self.rho
        with torch.no_grad():
            v = self.V(self.to_x(y))
        if self.kind == "boundary":
            target = torch.full_like(v, rho)
            active = torch.ones_like(v, dtype=torch.bool)
        else:
            outside = v > rho
            inside_core = v < _FLOOR * rho
            active = outside | inside_core
            if not torch.any(active):
                return y
            target = torch.where(inside_core, torch.full_like(v, _FLOOR * rho),
                                 torch.full_like(v, rho))
        ya = y[active]
        ta = target[active]
        va = v[active]
        s = torch.sqrt(ta / va.clamp(min=torch.finfo(self.dtype).tiny))
        todo = torch.arange(ya.shape[0], device=ya.device)
        for _ in range(n_newton):
            # one pass gives V and its gradient; converged rows leave the batch
            yt, tt, st = ya[todo], ta[todo], s[todo]
            vt, g = self._v_and_grad(yt * st[:, None])
            phi = vt - tt
            left = torch.abs(phi) / tt >= 1e-13
            if not torch.any(left):
                break
            yt, tt, st, phi, g = yt[left], tt[left], st[left], phi[left], g[left]
            todo = todo[left]
            dphi = (g * yt).sum(dim=1)
            good = dphi > 0
            step = torch.where(good, phi / torch.where(good, dphi, torch.ones_like(dphi)),
                               torch.zeros_like(phi))
            # keep the scale positive and move at most a factor 2 per iteration
            s[todo] = torch.clamp(st - step, min=0.5 * st, max=2.0 * st)
        y = y.clone()
        y[active] = ya * s[:, None]
        return y

    def project(self, d, v, normal):
        """Project directions ``d`` onto the tangent cone of the region.

        ``v`` and ``normal`` are those returned by :meth:`evaluate` at the points.
        Boundary: the tangent space of ``{V = rho}``. Sublevel: only points on the
        boundary lose an outward normal component; interior points are free.
        """
        dn = (d * normal).sum(dim=1, keepdim=True)
        if self.kind == "sublevel":
            on_boundary = (v >= self.rho * (1 - 1e-9))[:, None] & (dn > 0)
            dn = torch.where(on_boundary, dn, torch.zeros_like(dn))
        return d - dn * normal

    def verify_counterexample(self, y):
        """Exact float64 re-check of a candidate counterexample.

        Returns the state (numpy) if ``V(x) <= rho``, ``V(x) > 0`` and
        ``Vdot(x) >= 0`` hold in float64, else None. The point is shrunk by a
        relative 1e-12 first if it lies a rounding error outside the level set.
        """
        T64 = self.T.to(dtype=torch.float64)
        x = (y.detach().to(dtype=torch.float64) @ T64.T).reshape(1, -1)
        for shrink in (1.0, 1.0 - 1e-12, 1.0 - 1e-9):
            xs = x * shrink
            v, vdot = lie_derivative(self.system, self.V, xs.detach())
            v, vdot = float(v[0].detach()), float(vdot[0].detach())
            if 0 < v <= self.rho and vdot >= 0 and math.isfinite(vdot):
                return xs[0].detach().cpu().numpy()
        return None
