"""The searched set at one level: levels, whitening, projection, retraction, crossings.

The formulations (``"sublevel"``, ``"boundary"``) and the evaluation paths are
described in :mod:`roacert._region`; the paths themselves are in
:mod:`roacert._region._evaluation`, the float64 counterexample checks in
:mod:`roacert._region._counterexample`.
"""

from __future__ import annotations

import copy
import math

import numpy as np
import torch

from roacert._region import _counterexample
from roacert._region._decrease import condition_label, decrease_label
from roacert._region._domain import DOMAIN_MODES, contain_counterexample, domain_constraint
from roacert._region._dtype import float_tensor, resolve_dtype
from roacert._region._evaluation import _hook, select_evaluation
from roacert._region._linearization import _hessian_at_origin, linearization_directions
from roacert.exceptions import NotPositiveDefiniteError, UnboundedLevelSetError
from roacert.systems._discrete import is_discrete

__all__ = ["ON_BOUNDARY", "REGION_KINDS", "STRUCTURES", "Region"]

REGION_KINDS = ("sublevel", "boundary")
STRUCTURES = ("auto", "none")

# Grid-march evaluations of V are done in slices of at most this many scalars
# (rows x dim), so that 4096 chains in 2000 dimensions do not need gigabytes.
_MARCH_ELEMENTS = 1 << 24

# Sublevel chains are kept at V >= _FLOOR * rho so that q = Vdot / V stays well
# conditioned; the excluded core {V < _FLOOR * rho} is covered by the limit of q at
# the origin, which the chains approach from outside (documented in Notes of
# ROACertifier).
_FLOOR = 1e-6
# a retracted point whose V is still above rho by this share (relative) is moved to
# the first crossing along its ray
_RETRACT_RTOL = 1e-9
# the first crossing of V = rho along a ray: a march of _N_MARCH points out to a
# distance doubled at most _MAX_DOUBLINGS times, then bisection
_N_MARCH, _MAX_DOUBLINGS = 48, 40

# Sublevel points with V >= rho * (1 - ON_BOUNDARY) are on the boundary: only there
# does the tangent-cone projection remove an outward component.
ON_BOUNDARY = 1e-9


def _check_level(rho):
    rho = float(rho)
    if not (math.isfinite(rho) and rho > 0):
        raise ValueError(f"rho must be a positive finite level, got {rho!r}")
    return rho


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
        Formulation, see :mod:`roacert._region`.
    transform : ndarray of shape (dim, dim), optional
        Whitening matrix ``T`` (``x = y @ T.T``); identity if None.
    dtype : torch.dtype
    device : str or torch.device
    structure : {"auto", "none"}, default="auto"
        ``"auto"`` uses the closed-form paths of :mod:`roacert._region` when ``V``
        exposes ``quadratic_form()`` (and ``system`` exposes ``linear_part()``);
        ``"none"`` always differentiates by autograd.
    directions : ndarray of shape (k, dim), optional
        Whitened start directions for :meth:`seed_directions`; computed from the
        linearisation (:func:`linearization_directions`) on first use if None.
    core : tuple (rate, direction[, scale]) or None, default=None
        The limit of the monitored quantity at the origin and the whitened unit
        direction along which it is reached: the largest value and the first
        direction of ``linearization_directions(A, H, T, return_values=True)``
        when ``H``, the Hessian of ``V`` at the origin, is positive definite (and
        true: a wrong ``hessian_at_origin`` gives a wrong rate). ``scale`` is the
        largest magnitude of those values (``|rate|`` when left out), the unit of
        "positive beyond rounding" in :meth:`core_counterexample`. For a ``V`` of
        local degree 1, the logarithmic norm of the linearization for its local
        norm (:func:`~roacert._region._homogeneous.log_norm`). Only the
        ``"sublevel"`` kind uses it: its supremum is at least ``rate``.
    kappa : float, default=0.0
        Margin: the monitored quantity is ``q + kappa`` (``Vdot + kappa V`` on the
        ``"boundary"`` kind). ``core`` is given with it already added.
    domain : Domain or None, default=None
        State constraint (:mod:`roacert._region._domain`).
    domain_mode : {"contain", "intersect"}, default="contain"
        ``"contain"``: the set is searched as without a domain (its containment is
        checked apart). ``"intersect"``: the searched set is cut by the domain
        (each ray up to its first exit), evaluation is by automatic
        differentiation, and the monitored quantity is the larger of the ratio
        and the domain's constraint
        (:func:`~roacert._region._domain.domain_constraint`).
    degree : {2, 1}, default=2
        V's local degree of homogeneity at the origin: the first guess of a
        radial scaling to a value of ``V`` is ``sqrt(target / V)`` for 2 and
        ``target / V`` for 1 (:meth:`radial_guess`).

    Attributes
    ----------
    path : {"linear-quadratic", "quadratic", "autograd"}
        How :meth:`evaluate` computes ``q`` and its gradient.
    sphere : bool
        True on the linear-quadratic path when the whitening makes ``V = |y|^2`` (to
        :data:`~roacert._region._linearization.SPHERE_TOL`): a step's product is then
        ``y Wy`` alone.
    core_rate : float or None
        The ``rate`` of ``core`` on the ``"sublevel"`` kind, else None.
    discrete : bool
        Whether ``system`` is a map ``F`` (:func:`~roacert.systems.is_discrete`):
        the monitored ratio is then ``(V(F(x)) - V(x)) / V(x)`` (+ ``kappa``).
        Only the ``"sublevel"`` kind accepts a map.
    """

    def __init__(self, system, V, rho, kind="sublevel", transform=None,
                 dtype=torch.float64, device="cpu", structure="auto", directions=None,
                 core=None, kappa=0.0, domain=None, domain_mode="contain", degree=2):
        if kind not in REGION_KINDS:
            raise ValueError(f"region must be one of {REGION_KINDS}, got {kind!r}")
        if structure not in STRUCTURES:
            raise ValueError(f"structure must be one of {STRUCTURES}, got {structure!r}")
        rho = _check_level(rho)
        self.system = system
        self.V = V
        self.rho = rho
        self.kind = kind
        self.dim = int(system.dim)
        self.discrete = is_discrete(system)
        if self.discrete and kind != "sublevel":
            raise ValueError(
                f"region={kind!r} does not apply to a discrete-time map: invariance of "
                "{V <= rho} under F needs V(F(x)) <= rho inside the set, not on its "
                "boundary only; use region='sublevel'.")
        kappa = float(kappa)
        if not (math.isfinite(kappa) and kappa >= 0):
            raise ValueError(f"kappa must be a finite float >= 0, got {kappa!r}")
        self.kappa = kappa
        if domain_mode not in DOMAIN_MODES:
            raise ValueError(f"domain_mode must be one of {DOMAIN_MODES}, got {domain_mode!r}")
        self.domain, self.domain_mode = domain, domain_mode
        # the domain that cuts the searched set (intersect): the chains sample it by
        # automatic differentiation, the monitored quantity gains the constraint
        self._cut = domain if domain is not None and domain_mode == "intersect" else None
        if self._cut is not None:
            structure = "none"
        self.dtype = resolve_dtype(dtype)
        self.device = torch.device(device)
        self.degree = 1 if degree == 1 else 2
        T = np.eye(self.dim) if transform is None else np.asarray(transform, dtype=float)
        if T.shape != (self.dim, self.dim) or not np.all(np.isfinite(T)):
            raise ValueError(f"transform must be a finite ({self.dim}, {self.dim}) matrix, "
                             f"got shape {T.shape}")
        self._T_np = T
        # no whitening (precondition=False, or a Hessian 2 I at the origin): the maps
        # between coordinates are skipped, which changes no value (y @ I == y exactly)
        self._identity = bool(np.array_equal(T, np.eye(self.dim)))
        self.T = torch.as_tensor(T, dtype=self.dtype, device=self.device)
        self.n_non_star_rays = 0
        self._reference = None
        self._directions = None if directions is None else np.asarray(directions, dtype=float)
        self.core_rate, self._core_direction, self._core_scale = None, None, 0.0
        if core is not None and kind == "sublevel" and np.isfinite(core[0]):
            direction = np.asarray(core[1], dtype=float).reshape(-1)
            if direction.shape != (self.dim,) or not np.all(np.isfinite(direction)):
                raise ValueError(f"core direction must be a finite ({self.dim},) vector")
            self.core_rate = float(core[0])
            self._core_direction = direction / np.linalg.norm(direction)
            scale = float(core[2]) if len(core) > 2 else abs(self.core_rate)
            self._core_scale = scale if np.isfinite(scale) else abs(self.core_rate)
        self._seed_values = None
        self._T_inv = None
        # the evaluation path, chosen once: the closed forms when the hooks allow them
        self.structure = structure
        self._evaluation = select_evaluation(system, V, T, structure, self._identity,
                                             self.dtype, self.device,
                                             discrete=self.discrete, kappa=kappa)

    def at_level(self, rho):
        """The same region at level ``rho``.

        A shallow copy: the level-independent state (whitening, the whitened
        forms and their tensors, the seed directions) is shared, read-only, and
        the level's own state (its float64 reference, the seed values at the
        level, the count of non-star rays) starts afresh. Equal to
        ``Region(system, V, rho, ...)`` with the same arguments, without
        recomputing the ``N x N`` products of the structured paths.

        Parameters
        ----------
        rho : float

        Returns
        -------
        Region
        """
        out = copy.copy(self)
        out.rho = _check_level(rho)
        out.n_non_star_rays = 0
        out._reference = None
        out._seed_values = None
        return out

    def reference(self):
        """The same region in float64 with autograd evaluation (the exact re-check)."""
        if self.dtype == torch.float64 and self.structure == "none":
            return self
        if self._reference is None:
            self._reference = Region(self.system, self.V, self.rho, kind=self.kind,
                                     transform=self._T_np, dtype=torch.float64,
                                     device=self.device, structure="none",
                                     directions=self._directions, kappa=self.kappa,
                                     domain=self.domain, domain_mode=self.domain_mode,
                                     degree=self.degree)
        return self._reference

    def seed_directions(self):
        """Unit whitened directions of the linearisation's stationary rays, both signs.

        Returns
        -------
        directions : torch.Tensor of shape (2 k, dim)
            ``+d`` and ``-d`` for every row ``d`` of :func:`linearization_directions`
            (or of the ``directions`` given at construction).
        """
        if self._directions is None:
            from roacert.systems._checks import jacobian_at_origin

            self._directions = linearization_directions(
                jacobian_at_origin(self.system, device=self.device),
                _hessian_at_origin(self.V, self.dim, device=self.device),
                self._T_np, discrete=self.discrete)
        D = float_tensor(self._directions, self.dtype, self.device)
        return torch.cat([D, -D])

    def seed_values(self):
        """The seed directions and the monitored quantity where each meets the level.

        Computed once per region (the sampler's looks at one level share it).

        Returns
        -------
        directions : torch.Tensor of shape (2 k, dim)
            As :meth:`seed_directions`.
        q : torch.Tensor of shape (2 k,)
            Monitored quantity at the first crossing of each ray with ``V = rho``
            (``-inf`` where it is NaN).
        """
        if self._seed_values is None:
            D = self.seed_directions()
            with torch.no_grad():
                q = torch.cat([self.evaluate(D[i:i + 1024] * self.radial_crossing(
                    D[i:i + 1024])[:, None], need_grad=False)[0]
                    for i in range(0, D.shape[0], 1024)])
            self._seed_values = (D, torch.nan_to_num(q, nan=-torch.inf))
        return self._seed_values

    def __getstate__(self):
        state = dict(self.__dict__)
        state["_reference"] = None
        state["_seed_values"] = None
        return state

    @property
    def path(self):
        """How :meth:`evaluate` computes ``q``: "linear-quadratic", "quadratic" or "autograd"."""
        return self._evaluation.path

    @property
    def sphere(self):
        """Whether the linear-quadratic path reads ``V`` as ``|y|^2``."""
        return self._evaluation.sphere

    # ------------------------------------------------------------------ geometry
    @property
    def manifold_dim(self):
        """Dimension of the searched set (``dim`` for sublevel, ``dim - 1`` for boundary)."""
        return self.dim if self.kind == "sublevel" else self.dim - 1

    def to_x(self, y):
        """Map whitened coordinates to states."""
        return y if self._identity else y @ self.T.T

    def to_y(self, x):
        """Map states to whitened coordinates (the inverse of :meth:`to_x`)."""
        if self._identity:
            return x
        if self._T_inv is None:
            self._T_inv = float_tensor(np.linalg.inv(self._T_np), self.dtype, self.device)
        return x @ self._T_inv.T

    def value(self, y):
        """``V`` at whitened points (no graph)."""
        return self._evaluation.value(self, y)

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

        Raises
        ------
        NonFiniteValueError
            If ``f`` or ``V`` gives NaN or inf at one of the points; the message
            names the state.
        """
        out = self._evaluation.evaluate(self, y, need_grad)
        if self._cut is None:
            return out
        return domain_constraint(self, y, need_grad, *out)

    def _radial_scale(self, v):
        """Exact scale factors of the retraction for a quadratic ``V`` (None: no move)."""
        rho = self.rho
        tiny = torch.finfo(self.dtype).tiny
        if self.kind == "boundary":
            return torch.sqrt(rho / v.clamp(min=tiny))
        outside = v > rho
        core = v < _FLOOR * rho
        if not bool(torch.any(outside | core)):
            return None
        target = torch.where(core, torch.full_like(v, _FLOOR * rho),
                             torch.where(outside, torch.full_like(v, rho), v))
        return torch.sqrt(target / v.clamp(min=tiny))

    def radial_guess(self, ratio):
        """The scale ``s`` with ``V(s y) = ratio V(y)``, ``V`` homogeneous of :attr:`degree`."""
        return ratio if self.degree == 1 else torch.sqrt(ratio)

    def retract_evaluate(self, y, need_grad=True):
        """:meth:`retract` then :meth:`evaluate`, fused when the path allows it.

        Returns
        -------
        y, q, grad, v, normal
        """
        if self._cut is not None:
            y = self.retract(y)
            return (y,) + self.evaluate(y, need_grad)
        return self._evaluation.retract_evaluate(self, y, need_grad)

    def radial_crossing(self, u, n_march=_N_MARCH, max_doublings=_MAX_DOUBLINGS):
        """Distance ``s`` along unit whitened directions ``u`` to the first ``V = rho``.

        Marches along each ray on a grid, finds the first sign change of
        ``V(s u) - rho`` and refines it by bisection. Raises
        :class:`~roacert.exceptions.UnboundedLevelSetError` when ``V`` stays below
        ``rho`` along a ray however far it is followed. With an ``"intersect"``
        domain, the distance to the ray's first exit from the domain where that
        comes first (:meth:`~roacert._region._domain.Domain.ray_exit`; rays that
        re-enter the domain behind it count as non-star rays).
        """
        s = self._level_crossing(u, n_march, max_doublings)
        if self._cut is not None:
            s, n_reentrant = self._cut.ray_exit(self.to_x(u), s)
            self.n_non_star_rays += n_reentrant
        return s

    def _level_crossing(self, u, n_march=_N_MARCH, max_doublings=_MAX_DOUBLINGS):
        rho = self.rho
        n = u.shape[0]
        with torch.no_grad():
            v1 = self.value(u)
            if torch.any(v1 <= 0) or not torch.all(torch.isfinite(v1)):
                bad = int(torch.nonzero(~(v1 > 0))[0, 0])
                xb = self.to_x(u[bad]).cpu().numpy()
                raise NotPositiveDefiniteError(
                    f"V(x) = {float(v1[bad]):.4g} <= 0 at x = {np.array2string(xb, precision=4)}:"
                    " the candidate must be positive away from the origin."
                )
            if self._evaluation.quadratic:
                # V(s u) = s^2 V(u): the crossing is exact
                return torch.sqrt(rho / v1)
            # locally homogeneous guess, then enlarge until every ray has crossed
            s_hi = self.radial_guess(rho / v1) * 2.0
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
            rows = max(1, _MARCH_ELEMENTS // (n_march * self.dim))
            vg = torch.cat([
                self.V(self.to_x((u[i:i + rows, None, :] * s_grid[i:i + rows, :, None])
                                 .reshape(-1, self.dim))).reshape(-1, n_march)
                for i in range(0, n, rows)])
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
                if torch.max((hi - lo) / hi) < max(1e-13, 4 * torch.finfo(self.dtype).eps):
                    break
        return lo

    def _retraction_targets(self, v):
        """Which points the retraction moves, and the value of ``V`` it moves them to."""
        rho = self.rho
        if self.kind == "boundary":
            return torch.ones_like(v, dtype=torch.bool), torch.full_like(v, rho)
        inside_core = v < _FLOOR * rho
        target = torch.where(inside_core, torch.full_like(v, _FLOOR * rho),
                             torch.full_like(v, rho))
        return (v > rho) | inside_core, target

    def retract(self, y, n_newton=30):
        """Map points back into the region (radial safeguarded Newton on ``V = rho``).

        Boundary: every point is moved along its ray onto ``{V = rho}``. Sublevel:
        points outside are moved onto the boundary, points too close to the origin
        are pushed out to ``V = _FLOOR * rho``. With an ``"intersect"`` domain,
        points outside it are then scaled along their ray onto its boundary
        (:meth:`~roacert._region._domain.Domain.ray_scale`).
        """
        y = self._retract_level(y, n_newton)
        if self._cut is not None:
            y = y * self._cut.ray_scale(self.to_x(y))[:, None]
        return y

    def _retract_level(self, y, n_newton):
        if self._evaluation.quadratic:
            s = self._radial_scale(self.value(y))
            return y if s is None else y * s[:, None]
        with torch.no_grad():
            v = self.V(self.to_x(y))
        active, target = self._retraction_targets(v)
        if not torch.any(active):
            return y
        ya = y[active]
        ta = target[active]
        va = v[active]
        s = self.radial_guess(ta / va.clamp(min=torch.finfo(self.dtype).tiny))
        todo = torch.arange(ya.shape[0], device=ya.device)
        converged = False
        for _ in range(n_newton):
            # one pass gives V and its gradient; converged rows leave the batch
            yt, tt, st = ya[todo], ta[todo], s[todo]
            vt, g = self._v_and_grad(yt * st[:, None])
            phi = vt - tt
            # 1e-13 in float64; a few units of roundoff in float32 (1e-13 is not
            # reachable there and every step would run all n_newton iterations)
            left = torch.abs(phi) / tt >= max(1e-13, 4 * torch.finfo(self.dtype).eps)
            if not torch.any(left):
                converged = True
                break
            yt, tt, st, phi, g = yt[left], tt[left], st[left], phi[left], g[left]
            todo = todo[left]
            dphi = (g * yt).sum(dim=1)
            good = dphi > 0
            step = torch.where(good, phi / torch.where(good, dphi, torch.ones_like(dphi)),
                               torch.zeros_like(phi))
            # keep the scale positive and move at most a factor 2 per iteration
            s[todo] = torch.clamp(st - step, min=0.5 * st, max=2.0 * st)
        ya = ya * s[:, None]
        if not converged:
            # where V does not increase along the ray at Newton's point (a
            # candidate whose sublevel set is not star-shaped) Newton stands still
            # and can leave a point outside the set: such points go to the first
            # crossing along their ray
            yb = ya[todo]
            with torch.no_grad():
                vb = self.V(self.to_x(yb))
            if self.kind == "boundary":
                stuck = torch.abs(vb - self.rho) > _RETRACT_RTOL * self.rho
            else:
                stuck = vb > self.rho * (1.0 + _RETRACT_RTOL)
            if torch.any(stuck):
                u = yb[stuck] / torch.linalg.vector_norm(yb[stuck], dim=1, keepdim=True)
                ya[todo[stuck]] = u * self._level_crossing(u)[:, None]
        y = y.clone()
        y[active] = ya
        return y

    def project(self, d, v, normal):
        """Project directions ``d`` onto the tangent cone of the region.

        ``v`` and ``normal`` are those returned by :meth:`evaluate` at the points.
        Boundary: the tangent space of ``{V = rho}``. Sublevel: only points on the
        boundary lose an outward normal component; interior points are free.
        """
        dn = torch.linalg.vecdot(d, normal)
        if self.kind == "sublevel":
            on_boundary = (v >= self.rho * (1 - ON_BOUNDARY)) & (dn > 0)
            dn = torch.where(on_boundary, dn, torch.zeros_like(dn))
        return torch.addcmul(d, normal, -dn[:, None])

    def check_bounded(self, y, radius, factor=1e4):
        """Raise if the level set is unbounded along the rays through ``y``.

        Chains that climb ``q`` on a candidate that is not radially unbounded
        drift along directions where ``V`` stays below ``rho``. For each ray through
        a row of ``y`` the first crossing of ``V = rho`` is searched out to
        ``factor * radius`` (``radius``: the typical distance of the region's
        boundary, e.g. the median start radius; whitened coordinates, where the
        level sets are spheres near the origin).

        Raises
        ------
        UnboundedLevelSetError
            Naming the state, when some ray does not cross the level within that
            distance. Quadratic candidates (bounded level sets) are not checked.
        """
        if self._evaluation.quadratic:
            return
        r = torch.linalg.vector_norm(y, dim=1)
        keep = r > 0
        if not bool(torch.any(keep)):
            return
        y, r = y[keep], r[keep]
        u = y / r[:, None]
        limit = float(factor) * float(radius)
        with torch.no_grad():
            s_hi = r.clamp(min=float(radius))
            while True:
                crossed = self.V(self.to_x(u * s_hi[:, None])) >= self.rho
                if bool(torch.all(crossed)):
                    return
                if bool(torch.any(~crossed & (s_hi >= limit))):
                    break
                s_hi = torch.where(crossed, s_hi, torch.clamp(s_hi * 4.0, max=limit))
        bad = int(torch.nonzero(~crossed & (s_hi >= limit))[0, 0])
        xb = self.to_x(y[bad]).cpu().numpy()
        raise UnboundedLevelSetError(
            f"A chain at x = {np.array2string(xb, precision=3)} escaped along a ray where V "
            f"stays below rho = {self.rho:.6g} out to {factor:.3g} times the typical radius "
            "of the region: the level set is not bounded. Use a radially unbounded candidate "
            "or a smaller level."
        )

    # ------------------------------------------------------------------ counterexamples
    def core_counterexample(self, max_halvings=30):
        """A float64 counterexample along the core direction when ``core_rate > 0``.

        Along the core direction ``Vdot / V`` tends to ``core_rate``. When that is
        positive beyond rounding (``core_rate > CORE_RATE_RTOL * core_scale``,
        ``core_scale`` the largest magnitude of the pencil's eigenvalues), points
        ``t u`` with ``t`` halved from the level's crossing ``max_halvings`` times
        (to a relative ``1e-9``), on both signs of the direction, are checked by
        :meth:`verify_counterexample`; the first whose ``Vdot / V`` is also at least
        half of ``core_rate`` (the linearization's effect, not a rounding of a
        cancelling sum) is returned. A ``core_rate`` within rounding of 0 (a
        marginal linear part) refutes nothing here: no level then has a negative
        bound (the floor), which leaves it inconclusive.

        Returns
        -------
        x : ndarray of shape (dim,) or None
        """
        return _counterexample.core_counterexample(self, max_halvings)

    def monitored_at(self, x):
        """The monitored quantity at one state ``x`` (original coordinates), float64.

        Parameters
        ----------
        x : array-like of shape (dim,)

        Returns
        -------
        float
            ``Vdot / V`` on the ``"sublevel"`` kind, ``Vdot`` on ``"boundary"``.
        """
        return _counterexample.monitored_at(self, x)

    def escape_counterexample(self, states):
        """A state of the set whose successor under the map leaves it (float64), or None.

        See :func:`~roacert._region._counterexample.escape_counterexample`: always
        None for a vector field or a quadratic candidate.

        Parameters
        ----------
        states : array-like of shape (m, dim)
            States in original coordinates.

        Returns
        -------
        x : ndarray of shape (dim,) or None
        """
        return _counterexample.escape_counterexample(self, states)

    def failed_condition(self, x):
        """Which condition the counterexample state ``x`` fails, in words.

        :attr:`condition`, or the domain's constraint of an ``"intersect"`` region.
        """
        return _counterexample.failed_condition(self, x)

    def contain_counterexample(self, generator=None):
        """A state of the level's set outside the domain, or None (no domain: None).

        See :func:`~roacert._region._domain.contain_counterexample`.
        """
        if self.domain is None:
            return None
        return contain_counterexample(self, generator)

    def quadratic_form(self):
        """``P`` of a candidate ``V = x^T P x`` (symmetrized), else None."""
        P = _hook(self.V, "quadratic_form")
        if P is None or P.shape != (self.dim, self.dim):
            return None
        return 0.5 * (P + P.T)

    @property
    def label(self):
        """The monitored ratio in words (``"Vdot / V"``, ``"(V(F(x)) - V(x)) / V"``, ...)."""
        return decrease_label(self.discrete, self.kappa)

    @property
    def condition(self):
        """The decrease condition a counterexample meets, in words (``"Vdot >= 0"``, ...)."""
        return condition_label(self.discrete, self.kappa)

    def verify_counterexample(self, y):
        """Exact float64 re-check of a candidate counterexample.

        Returns the state (numpy) if ``V(x) <= rho``, ``V(x) > 0`` and the
        decrease fails (:attr:`condition`: ``Vdot(x) >= 0`` for a vector field
        without margin) in float64, else None. The point is shrunk by a
        relative 1e-12 first if it lies a rounding error outside the level set.
        """
        return _counterexample.verify_counterexample(self, y)
