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

Closed-form paths. When the candidate exposes ``quadratic_form()`` (``V = x^T P x``,
e.g. :class:`~roacert.lyapunov.QuadraticLyapunov`) the retraction is an exact radial
scaling and ``grad Vdot = 2 P f + J_f^T (2 P x)`` needs one vector-Jacobian product
through ``f`` instead of a double backward pass. When the system also exposes
``linear_part()`` (``f = M x``, :class:`~roacert.systems.LinearSystem`), ``q`` is a
ratio of two quadratic forms in ``y`` and one step costs a single matrix product
for value, gradient, normal and retraction together: ``(batch, dim) x (dim, dim)``
with ``Wy`` when the whitening makes ``V = |y|^2`` (:attr:`Region.sphere`, the
default), ``(batch, dim) x (dim, 2 dim)`` with ``[Py | Wy]`` otherwise.
``structure="none"`` forces automatic differentiation (the reference, used by
the tests to check the closed forms). That general path differentiates ``Vdot``
only (the ratio's gradient is ``(grad Vdot - q grad V) / V`` with the ``grad V``
the Lie derivative already has) in the original coordinates, and maps both
gradients to whitened coordinates in one product; for a dense linear ``f`` and
quadratic ``V`` given as black boxes it runs ten ``N x N`` products per step (two
for the retraction's ``V``, three for ``f``, ``V`` and ``grad V``, three for the
second-order backward pass, two for the map back), ten times the whitened
linear-quadratic path's single product.

The region is assumed star-shaped with respect to the origin: along each ray the
first crossing of ``V = rho`` bounds the region. Along each start ray the value of
``V`` is checked to increase up to the crossing; a violation is counted in
:attr:`Region.n_non_star_rays`.
"""

from __future__ import annotations

import copy
import math

import numpy as np
import scipy.linalg
import torch

from roacert.exceptions import (
    NonFiniteValueError,
    NotPositiveDefiniteError,
    RoacertError,
    UnboundedLevelSetError,
)
from roacert.lyapunov import lie_derivative

__all__ = ["Region", "REGION_KINDS", "STRUCTURES", "linearization_directions",
           "preconditioner", "resolve_dtype"]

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

# Sublevel points with V >= rho * (1 - ON_BOUNDARY) are on the boundary: only there
# does the tangent-cone projection remove an outward component.
ON_BOUNDARY = 1e-9

# On the linear-quadratic path, whitening by the quadratic form makes V = |y|^2 up to
# the rounding of T; when T^T P T is the identity to this tolerance, the path reads
# V from |y|^2 and needs no product with it (half the flops of a step). The
# difference is at most this relative amount in the working V, and every reported
# value is re-evaluated exactly by the float64 reference.
SPHERE_TOL = 1e-9


def _is_sphere_form(B):
    """Whether the form ``B`` is the identity to :data:`SPHERE_TOL` (max-abs)."""
    return bool(np.max(np.abs(B - np.eye(B.shape[0]))) <= SPHERE_TOL)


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


# core_rate is "positive" for a refutation only above this share of the largest
# magnitude of the pencil's eigenvalues (rounding of the eigensolver is ~1e-15 dim)
CORE_RATE_RTOL = 1e-8


def _hessian_at_origin(V, dim, device="cpu"):
    """Hessian of V at the origin (numpy, float64), or None if unavailable.

    ``V`` is evaluated on ``device`` (that of a candidate whose parameters live on a GPU).
    """
    method = getattr(V, "hessian_at_origin", None)
    if callable(method):
        return np.asarray(method(), dtype=float)
    if dim > 256:
        return None
    zero = torch.zeros(dim, dtype=torch.float64, device=device)

    def scalar(x):
        return V(x.unsqueeze(0)).reshape(())

    try:
        H = torch.autograd.functional.hessian(scalar, zero)
    except Exception:  # a candidate that is not twice differentiable at 0
        return None
    return H.detach().cpu().numpy()


def _hook(obj, name):
    """Result of an optional structure hook (``quadratic_form``, ``linear_part``)."""
    method = getattr(obj, name, None)
    if not callable(method):
        return None
    out = method()
    return None if out is None else np.asarray(out, dtype=float)


def preconditioner(V, dim, hessian="compute", device="cpu"):
    """Whitening matrix ``T`` (numpy, float64) with ``x = T @ y``.

    ``T = L^{-T}`` where ``L L^T = H / 2`` and ``H`` is the Hessian of ``V`` at the
    origin, so that ``V`` is ``|y|^2`` to second order. The identity is returned
    when the Hessian is not available or not positive definite (then ``V`` is not
    locally quadratic and whitening does not apply).

    Parameters
    ----------
    V : callable
        Lyapunov candidate, ``(batch, dim) -> (batch,)``.
    dim : int
        State dimension.
    hessian : "compute", ndarray of shape (dim, dim) or None, default="compute"
        An already computed Hessian of ``V`` at the origin, ``None`` for "not
        available", or ``"compute"`` to take it by autograd.
    device : torch.device or str, default="cpu"
        Where ``V`` is evaluated for ``"compute"`` (that of a candidate whose
        parameters live on a GPU).

    Returns
    -------
    T : ndarray of shape (dim, dim)
        Upper triangular; pass it as ``Region(..., transform=T)``.
    """
    H = _hessian_at_origin(V, dim, device) if isinstance(hessian, str) else hessian
    if H is None or not np.all(np.isfinite(H)):
        return np.eye(dim)
    P = 0.5 * (H + H.T) / 2.0
    try:
        L = np.linalg.cholesky(P)
    except np.linalg.LinAlgError:
        return np.eye(dim)
    # L^{-T} by triangular inversion (a third of the flops of a general inverse)
    inv, info = scipy.linalg.lapack.dtrtri(L, lower=1)
    if info != 0:
        return np.eye(dim)
    return np.ascontiguousarray(np.tril(inv).T)


def linearization_directions(A, H=None, transform=None, return_values=False):
    """Stationary directions of the linearised decay ratio, in whitened coordinates.

    Near the origin ``Vdot / V`` is the ratio of quadratic forms
    ``x^T (A^T P + P A) x / x^T P x`` with ``A`` the Jacobian of ``f`` and
    ``P = H / 2`` half the Hessian of ``V`` at the origin; its stationary directions
    are the generalized eigenvectors of that pencil. For a linear system with a
    quadratic candidate they are the exact maximisers at every level; for a
    nonlinear system they are the directions along which the linearisation decays
    slowest or fastest, and a natural set of places to start looking.

    Parameters
    ----------
    A : ndarray of shape (dim, dim)
        Jacobian of the vector field at the origin.
    H : ndarray of shape (dim, dim) or None, default=None
        Hessian of ``V`` at the origin; ``None`` uses the identity.
    transform : ndarray of shape (dim, dim) or None, default=None
        Whitening matrix ``T`` (``x = T y``) of the region.
    return_values : bool, default=False
        Also return the eigenvalues: the values of the linearised ratio along the
        directions. With ``H`` the true Hessian (positive definite), the largest
        is the limit of ``Vdot / V`` at the origin along its direction, so the
        supremum of ``Vdot / V`` over any ``{0 < V <= rho}`` is at least that.

    Returns
    -------
    values : ndarray of shape (dim,)
        Only with ``return_values``: the eigenvalues, decreasing.
    directions : ndarray of shape (dim, dim)
        Unit rows in whitened coordinates, by decreasing eigenvalue.
    """
    A = np.asarray(A, dtype=float)
    dim = A.shape[0]
    T = np.eye(dim) if transform is None else np.asarray(transform, dtype=float)
    P = np.eye(dim) if H is None else 0.5 * (np.asarray(H, dtype=float) + np.asarray(H).T) / 2
    G = A.T @ P
    W = T.T @ (G + G.T) @ T  # G + G^T = A^T P + P A
    B = T.T @ P @ T
    W = 0.5 * (W + W.T)
    B = 0.5 * (B + B.T)
    pencil = True
    if _is_sphere_form(B):
        # whitened by P itself (the default preconditioner): the pencil is W alone
        vals, vecs = np.linalg.eigh(W)
    else:
        try:
            vals, vecs = scipy.linalg.eigh(W, B)
        except (np.linalg.LinAlgError, ValueError):
            vals, vecs = np.linalg.eigh(W)
            pencil = False  # B is not positive definite: W's values are not the ratio's
    vecs = vecs[:, ::-1].T
    vecs = vecs / np.linalg.norm(vecs, axis=1, keepdims=True)
    if not return_values:
        return vecs
    return (vals[::-1] if pencil else np.full(dim, np.nan)), vecs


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
        Formulation, see the module docstring.
    transform : ndarray of shape (dim, dim), optional
        Whitening matrix ``T`` (``x = y @ T.T``); identity if None.
    dtype : torch.dtype
    device : str or torch.device
    structure : {"auto", "none"}, default="auto"
        ``"auto"`` uses the closed-form paths of the module docstring when ``V``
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
        "positive beyond rounding" in :meth:`core_counterexample`. Only the
        ``"sublevel"`` kind uses it: its supremum is at least ``rate``.

    Attributes
    ----------
    path : {"linear-quadratic", "quadratic", "autograd"}
        How :meth:`evaluate` computes ``q`` and its gradient.
    sphere : bool
        True on the linear-quadratic path when the whitening makes ``V = |y|^2``
        (to :data:`SPHERE_TOL`): a step's product is then ``y Wy`` alone.
    core_rate : float or None
        The ``rate`` of ``core`` on the ``"sublevel"`` kind, else None.
    """

    def __init__(self, system, V, rho, kind="sublevel", transform=None,
                 dtype=torch.float64, device="cpu", structure="auto", directions=None,
                 core=None):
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
        self.dtype = resolve_dtype(dtype)
        self.device = torch.device(device)
        self.structure = structure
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
        self.path = "autograd"
        self.sphere = False
        P = _hook(V, "quadratic_form") if structure == "auto" else None
        if P is not None and P.shape == (self.dim, self.dim):
            # V's form (exact for a symmetric P; a user's P need not be symmetric, and
            # the gradients below read x P as half the gradient of V)
            P = 0.5 * (P + P.T)
            M = _hook(system, "linear_part")
            Py = T.T @ P @ T
            Py = 0.5 * (Py + Py.T)
            self._Py = self._tensor(Py)
            if M is not None and M.shape == (self.dim, self.dim):
                # q = (y Wy y) / (y Py y): one GEMM gives value, gradient and normal;
                # whitened (Py = I): q = (y Wy y) / |y|^2 and the GEMM is with Wy alone
                G = M.T @ P
                Wy = T.T @ (G + G.T) @ T  # G + G^T = M^T P + P M, the form of Vdot
                Wy = 0.5 * (Wy + Wy.T)
                self.sphere = _is_sphere_form(Py)
                self._PW = self._tensor(Wy if self.sphere else np.hstack([Py, Wy]))
                self.path = "linear-quadratic"
            else:
                # y -> [x | x P] in one GEMM; grad Vdot = 2 P f + J^T (2 P x). Without
                # whitening the products with T (and with P = I) are skipped: they
                # copy their operand exactly, and on V = |x|^2 (the rotated cubic)
                # they were 5 of a step's 9 (N, N) products
                self._TP = None if self._identity else self._tensor(np.hstack([T.T, T.T @ P]))
                self._P = None if np.array_equal(P, np.eye(self.dim)) else self._tensor(P)
                self.path = "quadratic"

    def _tensor(self, a):
        return torch.tensor(np.array(a, dtype=float), dtype=self.dtype, device=self.device)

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
                                     directions=self._directions)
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
                self._T_np)
        D = self._tensor(self._directions)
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
            self._T_inv = self._tensor(np.linalg.inv(self._T_np))
        return x @ self._T_inv.T

    def value(self, y):
        """``V`` at whitened points (no graph)."""
        with torch.no_grad():
            if self.sphere:
                return (y * y).sum(dim=1)
            if self.path != "autograd":
                return ((y @ self._Py) * y).sum(dim=1)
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

        Raises
        ------
        NonFiniteValueError
            If ``f`` or ``V`` gives NaN or inf at one of the points; the message
            names the state.
        """
        if self.path == "linear-quadratic":
            return self._from_products(y, *self._lq_products(y), need_grad)
        if self.path == "quadratic":
            return self._evaluate_quadratic(y, need_grad)
        return self._evaluate_autograd(y, need_grad)

    def _evaluate_autograd(self, y, need_grad, x=None):
        """Automatic-differentiation path of :meth:`evaluate` (``x``: ``to_x(y)`` if known).

        Differentiates in the original coordinates and only ``Vdot``: the ratio's
        gradient is ``(grad Vdot - q grad V) / V`` with the ``grad V`` that the Lie
        derivative already computed, and both gradients go to whitened coordinates
        in one product with ``T``. That saves the backward pass through ``V`` that
        differentiating ``Vdot / V`` as a whole costs, and the one through ``to_x``.
        """
        y = y.detach()
        x = self.to_x(y) if x is None else x
        n = y.shape[0]
        with torch.enable_grad():
            xg = x.detach().requires_grad_(True)
            v, vdot, grad_v = lie_derivative(self.system, self.V, xg, create_graph=need_grad,
                                             return_grad=True)
            grad = normal = None
            if need_grad:
                (g_vdot,) = torch.autograd.grad(vdot.sum(), xg)
        v, vdot, grad_v = v.detach(), vdot.detach(), grad_v.detach()
        sublevel = self.kind == "sublevel"
        q = vdot / v if sublevel else vdot
        if need_grad:
            g_q = (g_vdot - q[:, None] * grad_v) / v[:, None] if sublevel else g_vdot
            if self._identity:
                grad, g_y = g_q, grad_v
            else:
                G = torch.cat([g_q, grad_v]) @ self.T
                grad, g_y = G[:n], G[n:]
            normal = g_y / torch.linalg.vector_norm(g_y, dim=1, keepdim=True).clamp(
                min=torch.finfo(self.dtype).tiny)
        self._check_finite(y, q, v, vdot, grad)
        return q, grad, v, normal

    def _check_finite(self, y, q, v, vdot, grad=None):
        ok = torch.isfinite(q)
        if grad is not None:
            ok = ok & torch.isfinite(grad).all(dim=1)
        if not bool(torch.all(ok)):
            bad = int(torch.nonzero(~ok)[0, 0])
            xb = self.to_x(y[bad]).cpu().numpy()
            what = "gradient of " if bool(torch.isfinite(q[bad])) else ""
            raise NonFiniteValueError(
                f"The {what}V or its Lie derivative is not finite at x = "
                f"{np.array2string(xb, precision=4)} (V = {float(v[bad]):.4g}, Vdot = "
                f"{float(vdot[bad]):.4g}); check that f and V are finite on the level set and"
                " that V > 0 away from the origin."
            )

    def _lq_products(self, y):
        """``(y Py, y Wy)`` of the linear-quadratic path (``y Py`` is ``y`` on a sphere)."""
        Z = y @ self._PW
        return (y, Z) if self.sphere else (Z[:, : self.dim], Z[:, self.dim:])

    def _from_products(self, y, Z1, Z2, need_grad, scale=None, v=None):
        """Linear-quadratic path: ``Z1 = y Py`` and ``Z2 = y Wy`` give everything.

        With ``scale`` (per row), the results are those at ``scale * y``: ``V`` and
        ``Vdot`` scale by ``scale**2``, the sublevel ratio not at all, its gradient
        by ``1 / scale`` and the normal not at all, so the products are never rescaled.
        """
        if v is None:
            v = torch.linalg.vecdot(y, Z1)
        vdot = torch.linalg.vecdot(y, Z2)
        q = vdot / v
        if scale is not None:
            s2 = scale * scale
            v, vdot = v * s2, vdot * s2
        if self.kind == "boundary":
            q = vdot
        grad = normal = None
        if need_grad:
            if self.kind == "sublevel":
                c = 2.0 / v if scale is None else 2.0 * scale / v
                grad = torch.addcmul(Z2 * c[:, None], Z1, (-q * c)[:, None])
            else:
                grad = Z2 * 2.0 if scale is None else Z2 * (2.0 * scale)[:, None]
            inv = 1.0 / torch.linalg.vector_norm(Z1, dim=1).clamp(min=torch.finfo(self.dtype).tiny)
            normal = Z1 * inv[:, None]
        # grad is finite wherever q and v are (it is a combination of Z1 and Z2)
        self._check_finite(y if scale is None else y * scale[:, None], q, v, vdot,
                           None if bool(torch.isfinite(q).all() & torch.isfinite(v).all())
                           else grad)
        return q, grad, v, normal

    def _quadratic_products(self, y):
        """``(x, x P)`` of whitened points ``y`` on the quadratic path."""
        if self._TP is None:
            return y, (y if self._P is None else y @ self._P)
        X = y @ self._TP
        return X[:, :self.dim], X[:, self.dim:]

    def _evaluate_quadratic(self, y, need_grad, xs=None):
        """Quadratic V, general f: one pass of f and one VJP (``xs``: ``(x, x P)`` of ``y``)."""
        y = y.detach()
        x, xP = self._quadratic_products(y) if xs is None else xs
        v = (x * xP).sum(dim=1)
        with torch.enable_grad():
            xg = x.detach().requires_grad_(need_grad)
            fx = self.system(xg)
            if not isinstance(fx, torch.Tensor) or fx.shape != x.shape:
                # the reference path raises the descriptive SystemShapeError
                lie_derivative(self.system, self.V, x)
            vdot = 2.0 * (xP * fx.detach()).sum(dim=1)
            q = vdot / v if self.kind == "sublevel" else vdot
            grad = normal = None
            if need_grad:
                (jtp,) = torch.autograd.grad(fx, xg, grad_outputs=2.0 * xP)
                fP = fx.detach() if self._P is None else fx.detach() @ self._P
                gvd = 2.0 * fP + jtp
                gq = (gvd - (2.0 * q)[:, None] * xP) / v[:, None] if self.kind == "sublevel" \
                    else gvd
                if self._identity:
                    grad, gv = gq, xP
                else:
                    G = torch.cat([gq, xP]) @ self.T
                    grad, gv = G[: y.shape[0]], G[y.shape[0]:]
                normal = gv / torch.linalg.vector_norm(gv, dim=1, keepdim=True).clamp(
                    min=torch.finfo(self.dtype).tiny)
        self._check_finite(y, q, v, vdot, grad)
        return q, grad, v, normal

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

    def retract_evaluate(self, y, need_grad=True):
        """:meth:`retract` then :meth:`evaluate`, fused when the path allows it.

        Returns
        -------
        y, q, grad, v, normal
        """
        if self.path == "linear-quadratic":
            Z1, Z2 = self._lq_products(y)
            v = torch.linalg.vecdot(y, Z1)
            s = self._radial_scale(v)
            out = self._from_products(y, Z1, Z2, need_grad, scale=s, v=v)
            return (y if s is None else y * s[:, None],) + out
        if self.path == "autograd":
            return self._retract_evaluate_autograd(y, need_grad)
        # quadratic path: V = x.xP comes with the product that evaluation needs anyway,
        # and the exact radial retraction scales that product, not the points again
        x, xP = self._quadratic_products(y)
        same = xP is x  # V = |y|^2 without whitening: one tensor
        s = self._radial_scale((x * xP).sum(dim=1))
        if s is not None:
            y = y * s[:, None]
            x = y if self._TP is None else x * s[:, None]
            xP = x if same else xP * s[:, None]
        return (y,) + self._evaluate_quadratic(y, need_grad, xs=(x, xP))

    def _retract_evaluate_autograd(self, y, need_grad):
        """Fused retraction and evaluation for the automatic-differentiation path.

        One pass of ``V`` (no graph) finds the points that must move and scales
        them by the radial guess ``sqrt(target / V)`` (exact when ``V`` is
        homogeneous of degree 2 along rays, as near the origin). The evaluation
        at the guesses gives ``V`` there for free: rows that meet the target to
        the retraction's tolerance are done, which saves the Newton pass that
        :meth:`retract` would spend to confirm them; the rest are retracted
        from their original position by :meth:`retract` and evaluated again, so
        the result is that of ``retract`` then ``evaluate``. The states of the
        scaled points are the scaled states of that first pass (``to_x`` is
        linear), so the evaluation needs no second product with ``T``.
        """
        with torch.no_grad():
            x = self.to_x(y)
            v0 = self.V(x)
        active, target = self._retraction_targets(v0)
        y_in = y
        if torch.any(active):
            # to_x is linear: the states of the scaled points are the scaled states
            scale = torch.where(active, torch.sqrt(
                target / v0.clamp(min=torch.finfo(self.dtype).tiny)), torch.ones_like(v0))
            y = y * scale[:, None]
            x = x * scale[:, None]
        q, grad, v, normal = self._evaluate_autograd(y, need_grad, x=x)
        tol = max(1e-13, 4 * torch.finfo(self.dtype).eps)
        miss = active & ~(torch.abs(v - target) / target < tol)
        if torch.any(miss):
            idx = torch.nonzero(miss)[:, 0]
            y_fix = self.retract(y_in[idx])
            out = self.evaluate(y_fix, need_grad=need_grad)
            y = y.clone()
            y[idx] = y_fix
            q, v = q.clone(), v.clone()
            q[idx], v[idx] = out[0], out[2]
            if need_grad:
                grad, normal = grad.clone(), normal.clone()
                grad[idx], normal[idx] = out[1], out[3]
        return y, q, grad, v, normal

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
            v1 = self.value(u)
            if torch.any(v1 <= 0) or not torch.all(torch.isfinite(v1)):
                bad = int(torch.nonzero(~(v1 > 0))[0, 0])
                xb = self.to_x(u[bad]).cpu().numpy()
                raise NotPositiveDefiniteError(
                    f"V(x) = {float(v1[bad]):.4g} <= 0 at x = {np.array2string(xb, precision=4)}:"
                    " the candidate must be positive away from the origin."
                )
            if self.path != "autograd":
                # V(s u) = s^2 V(u): the crossing is exact
                return torch.sqrt(rho / v1)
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

    def starts(self, n, generator):
        """``n`` independent start points (whitened) spread over the region."""
        u = torch.randn(n, self.dim, generator=generator, dtype=self.dtype, device=self.device)
        return self.starts_along(u, generator)

    def starts_along(self, u, generator):
        """Start points along the (not necessarily unit) whitened directions ``u``.

        Boundary: the crossing of ``V = rho`` along each ray. Sublevel: a point of
        the ray inside the region, at the radius of a uniform draw from the ball.
        """
        n = u.shape[0]
        u = u / torch.linalg.vector_norm(u, dim=1, keepdim=True)
        s = self.radial_crossing(u)
        if self.kind == "sublevel":
            w = torch.rand(n, generator=generator, dtype=self.dtype, device=self.device)
            s = s * w.clamp(min=1e-3) ** (1.0 / self.dim)
        return u * s[:, None]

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
        are pushed out to ``V = _FLOOR * rho``.
        """
        if self.path != "autograd":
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
        s = torch.sqrt(ta / va.clamp(min=torch.finfo(self.dtype).tiny))
        todo = torch.arange(ya.shape[0], device=ya.device)
        for _ in range(n_newton):
            # one pass gives V and its gradient; converged rows leave the batch
            yt, tt, st = ya[todo], ta[todo], s[todo]
            vt, g = self._v_and_grad(yt * st[:, None])
            phi = vt - tt
            # 1e-13 in float64; a few units of roundoff in float32 (1e-13 is not
            # reachable there and every step would run all n_newton iterations)
            left = torch.abs(phi) / tt >= max(1e-13, 4 * torch.finfo(self.dtype).eps)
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
        if self.path != "autograd":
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
        if self.core_rate is None or not self.core_rate > CORE_RATE_RTOL * self._core_scale:
            return None
        u = self._tensor(self._core_direction)[None]
        for sign in (1.0, -1.0):
            try:
                t = float(self.radial_crossing(sign * u)[0])
            except RoacertError:
                continue
            if not (math.isfinite(t) and t > 0):
                continue
            for k in range(max_halvings + 1):
                x = self.verify_counterexample(sign * u[0] * (t * 0.5 ** k))
                if x is not None and self.monitored_at(x) >= 0.5 * self.core_rate:
                    return x
        return None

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
        xs = torch.as_tensor(np.asarray(x, dtype=float), dtype=torch.float64,
                             device=self.device).reshape(1, -1)
        v, vdot = lie_derivative(self.system, self.V, xs)
        v, vdot = float(v[0].detach()), float(vdot[0].detach())
        return vdot / v if self.kind == "sublevel" else vdot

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
