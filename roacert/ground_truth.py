"""Problems whose certified answer is known exactly, for tests, benchmarks and audits.

Linear systems with quadratic candidates
    For ``dx/dt = M x`` and ``V(x) = x^T P x`` the Lie derivative is
    ``Vdot = x^T W x`` with ``W = M^T P + P M``. The maximum of ``Vdot`` on
    ``{V = rho}`` is ``rho * lambda_max(W, P)`` (largest eigenvalue of the
    symmetric-definite pencil) and the supremum of ``Vdot / V`` on
    ``{0 < V <= rho}`` is ``lambda_max(W, P)`` itself, for every ``rho``.

Rotated separable cubic systems with ``V = |x|^2``
    For :class:`~roacert.systems.SeparableCubic` the maximum of ``Vdot`` on
    ``{V = rho}`` is ``2 max_i(b_i rho^2 - a_i rho)`` (at a coordinate vertex of the
    rotated frame), the supremum of ``Vdot / V`` on ``{0 < V <= rho}`` is
    ``2 max_i(b_i rho - a_i)``, and the exact largest level is ``min_i a_i / b_i``.

Discrete-time maps
    Linear maps with quadratic candidates (:func:`discrete_linear_quadratic_case`,
    :func:`map_pencil_max`) and radially scaled normal maps
    (:func:`scaled_normal_map_case`); their answers are derived in
    :mod:`roacert._ground_truth_maps`.
Rotated separable systems of mixed powers with ``V = |x|^2`` (the hard cases)
    :class:`SeparablePower` generalises the cubic to ``dy_i/dt = -a_i y_i +
    b_i y_i^(2 m_i - 1)``; the same convexity argument gives the exact answers
    (:meth:`SeparablePowerCase.exact`). A high power ``m_i`` makes the vertex of
    axis ``i`` a *sharp* peak of ``Vdot / V`` on the level set: its basin, for
    chains that climb ``Vdot / V`` from a uniform start, is a share of the
    directions that falls exponentially with the dimension, while it widens at
    large levels (the term grows like ``rho^(m_i - 1)``).
    :func:`sharp_peak_case`, :func:`peak_widths_case` and
    :func:`misleading_rays_case` build the three families of the audit suite.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from importlib import resources

import numpy as np
import scipy.linalg
from sklearn.utils import check_random_state

from roacert._ground_truth_maps import (
    ScaledNormalMap,
    ScaledNormalMapCase,
    discrete_linear_quadratic_case,
    map_pencil_max,
    scaled_normal_map_case,
)
from roacert.lyapunov import QuadraticLyapunov
from roacert.systems import LinearSystem, SeparableCubic
from roacert.systems._base import _TensorCache
from roacert.systems._separable import _haar_orthogonal

__all__ = [
    "LinearQuadraticCase",
    "linear_quadratic_case",
    "SeparableCubicCase",
    "separable_cubic_case",
    "SeparablePower",
    "SeparablePowerCase",
    "sharp_peak_case",
    "peak_widths_case",
    "misleading_rays_case",
    "pencil_max",
    "load_vdp_reference",
    "van_der_pol_roa_area",
    "simulated_roa_area_2d",
    "map_pencil_max",
    "discrete_linear_quadratic_case",
    "ScaledNormalMap",
    "ScaledNormalMapCase",
    "scaled_normal_map_case",
    "two_machine_roa_area",
]


def pencil_max(M, P):
    """``lambda_max(M^T P + P M, P)``: the exact supremum of ``Vdot / V``.

    Parameters
    ----------
    M : array-like of shape (n, n)
        Matrix of the linear system ``dx/dt = M x``.
    P : array-like of shape (n, n)
        Symmetric positive definite matrix of ``V(x) = x^T P x``.

    Returns
    -------
    ratio_max : float
        Largest generalized eigenvalue of the pencil ``(M^T P + P M, P)``: the
        supremum of ``Vdot / V`` over ``x != 0`` (attained along its eigenvector).

    Examples
    --------
    >>> import numpy as np
    >>> from roacert.ground_truth import pencil_max
    >>> pencil_max(-np.eye(2), np.eye(2))
    -2.0
    """
    M = np.asarray(M, dtype=float)
    P = np.asarray(P, dtype=float)
    W = M.T @ P + P @ M
    return float(scipy.linalg.eigh(W, P, eigvals_only=True)[-1])


@dataclass
class LinearQuadraticCase:
    """A dense linear system, a quadratic candidate and the exact answers.

    Attributes
    ----------
    system : LinearSystem
    V : QuadraticLyapunov
    ratio_max : float
        Exact supremum of ``Vdot / V`` (negative: every level is certified in the
        sublevel formulation).
    """

    system: LinearSystem
    V: QuadraticLyapunov
    ratio_max: float

    def exact(self, region, rho=1.0):
        """Exact supremum of the monitored quantity at level ``rho``.

        Parameters
        ----------
        region : {"sublevel", "boundary"}
            ``"sublevel"``: ``sup Vdot / V`` on ``{0 < V <= rho}``;
            ``"boundary"``: ``max Vdot`` on ``{V = rho}``.
        rho : float, default=1.0

        Returns
        -------
        value : float
        """
        _check_region(region)
        return self.ratio_max if region == "sublevel" else rho * self.ratio_max


def _check_region(region):
    if region not in ("sublevel", "boundary"):
        raise ValueError(f"region must be 'sublevel' or 'boundary', got {region!r}")


def linear_quadratic_case(n, random_state=None):
    """Dense non-normal Hurwitz ``M`` and ``P`` from ``M^T P + P M = -Q`` with a random ``Q``.

    ``Q = B B^T / n + 0.1 I`` with Gaussian ``B``, so the candidate is not the
    trivial ``Q = I`` one.

    Parameters
    ----------
    n : int
        State dimension.
    random_state : None, int or numpy.random.RandomState, default=None
        Seeds the system (:meth:`LinearSystem.random_dense
        <roacert.systems.LinearSystem.random_dense>`) and ``Q``.

    Returns
    -------
    case : LinearQuadraticCase
        The system, the candidate and the exact supremum ``ratio_max`` of
        ``Vdot / V`` (every level is certifiable: the set is invariant at all
        scales).

    Examples
    --------
    >>> from roacert.ground_truth import linear_quadratic_case
    >>> case = linear_quadratic_case(4, random_state=0)
    >>> bool(case.ratio_max < 0)
    True
    """
    rng = check_random_state(random_state)
    system = LinearSystem.random_dense(n, random_state=rng.randint(2**31 - 1))
    B = rng.standard_normal((n, n))
    Q = B @ B.T / n + 0.1 * np.eye(n)
    V = QuadraticLyapunov.from_linearization(system, Q=Q)
    return LinearQuadraticCase(system=system, V=V, ratio_max=pencil_max(system.M, V.P))


@dataclass
class SeparableCubicCase:
    """A rotated separable cubic system, ``V = |x|^2`` and the exact answers.

    Attributes
    ----------
    system : SeparableCubic
    V : QuadraticLyapunov
        ``V(x) = x^T x``.
    rho_star : float
        Exact largest certifiable level ``min_i a_i / b_i``.
    """

    system: SeparableCubic
    V: QuadraticLyapunov
    rho_star: float

    def exact(self, region, rho):
        """Exact supremum of the monitored quantity at level ``rho``.

        Parameters
        ----------
        region : {"sublevel", "boundary"}
            ``"sublevel"``: ``sup Vdot / V`` on ``{0 < V <= rho}``, that is
            ``2 max_i(b_i rho - a_i)``; ``"boundary"``: ``max Vdot`` on
            ``{V = rho}``, that is ``2 max_i(b_i rho^2 - a_i rho)`` (with
            ``rho^(m_i - 1)`` and ``rho^(m_i)`` for a :class:`SeparablePower`).
        rho : float

        Returns
        -------
        value : float
            Negative exactly when ``rho < rho_star``.
        """
        _check_region(region)
        # the powers m_i of a SeparablePower (2: the cubic), see its Notes
        a, b, m = self.system.a, self.system.b, getattr(self.system, "m", 2)
        ratio = 2.0 * np.max(b * float(rho) ** (m - 1) - a)
        return float(ratio if region == "sublevel" else rho * ratio)


def separable_cubic_case(n, random_state=None, **kwargs):
    """Random :class:`~roacert.systems.SeparableCubic` of dimension ``n`` with ``V = |x|^2``.

    Parameters
    ----------
    n : int
        State dimension.
    random_state : None, int or numpy.random.RandomState, default=None
        Seeds the coefficients and the rotation.
    **kwargs
        Go to :meth:`SeparableCubic.random <roacert.systems.SeparableCubic.random>`.

    Returns
    -------
    case : SeparableCubicCase
        The system, ``V = |x|^2`` and the exact largest level ``rho_star``.

    Examples
    --------
    >>> from roacert.ground_truth import separable_cubic_case
    >>> case = separable_cubic_case(3, random_state=0)
    >>> bool(case.exact("sublevel", 0.9 * case.rho_star) < 0)
    True
    """
    system = SeparableCubic.random(n, random_state=random_state, **kwargs)
    V = QuadraticLyapunov(np.eye(n))
    return SeparableCubicCase(system=system, V=V,
                              rho_star=float(np.min(system.a / system.b)))


class SeparablePower:
    """``x = U y`` with ``dy_i/dt = -a_i y_i + b_i y_i^(2 m_i - 1)``: mixed powers, exact answer.

    Parameters
    ----------
    a : array-like of shape (dim,)
        Linear decay rates, all positive.
    b : array-like of shape (dim,)
        Coefficients of the destabilising terms, all positive.
    m : array-like of int of shape (dim,)
        Powers, all at least 2 (``m_i = 2`` is the cubic term of
        :class:`~roacert.systems.SeparableCubic`).
    U : array-like of shape (dim, dim), default=None
        Orthogonal rotation; ``None`` is the identity.

    Attributes
    ----------
    dim : int
    a, b, m, U : ndarray

    Notes
    -----
    With ``V(x) = |x|^2 = |y|^2`` and ``s_i = y_i^2 >= 0``,

    ``Vdot = 2 sum_i (-a_i s_i + b_i s_i^(m_i))``,

    a sum of convex functions of single coordinates (``m_i >= 2``, ``b_i > 0``), so
    a convex function of ``s``. On ``{V = r}`` the vector ``s`` ranges over the
    simplex ``{s >= 0, sum(s) = r}``, whose extreme points are the vertices
    ``s = r e_i``; a convex function attains its maximum over a polytope at an
    extreme point, hence ``max_{V = r} Vdot = 2 max_i (b_i r^(m_i) - a_i r)`` and
    ``max_{V = r} Vdot / V = 2 max_i (b_i r^(m_i - 1) - a_i)``. Each term is
    increasing in ``r``, so the supremum of ``Vdot / V`` on ``{0 < V <= rho}`` is
    its value at ``r = rho``. It is negative exactly when ``b_i rho^(m_i - 1) < a_i``
    for every ``i``: the exact largest level is
    ``rho* = min_i (a_i / b_i)^(1 / (m_i - 1))``, and at every level above it the
    vertex of the minimising axis (both signs) has ``Vdot > 0``.
    """

    time = "continuous"

    def __init__(self, a, b, m, U=None):
        a = np.asarray(a, dtype=np.float64).ravel()
        b = np.asarray(b, dtype=np.float64).ravel()
        m = np.asarray(m).ravel()
        if not (a.shape == b.shape == m.shape) or a.size == 0:
            raise ValueError(f"a, b and m must have the same length >= 1, got {a.shape}, "
                             f"{b.shape}, {m.shape}.")
        if np.any(a <= 0) or np.any(b <= 0) or not np.all(np.isfinite(a * b)):
            raise ValueError("a and b must be finite and positive.")
        if np.any(m != np.round(m)) or np.any(m < 2):
            raise ValueError(f"the powers m must be integers >= 2, got {m}.")
        n = a.size
        U = np.eye(n) if U is None else np.asarray(U, dtype=np.float64)
        if U.shape != (n, n) or not np.allclose(U.T @ U, np.eye(n), atol=1e-10):
            raise ValueError(f"U must be an orthogonal ({n}, {n}) matrix.")
        self.dim = int(n)
        self._a, self._b, self._U = _TensorCache(a), _TensorCache(b), _TensorCache(U)
        self._m = m.astype(int)
        self._m.setflags(write=False)
        # an indicator of the axes of each power: every power term is an integer power
        self._axes = [(int(k), _TensorCache((self._m == k).astype(np.float64)))
                      for k in np.unique(self._m)]

    a = property(lambda self: self._a.array, doc="Linear decay rates.")
    b = property(lambda self: self._b.array, doc="Coefficients of the power terms.")
    m = property(lambda self: self._m, doc="Powers.")
    U = property(lambda self: self._U.array, doc="Rotation ``x = U y``.")

    def __call__(self, x):
        U = self._U.get(x)
        y = x @ U
        terms = sum(axes.get(x) * y ** (2 * k - 1) for k, axes in self._axes)
        dy = -self._a.get(x) * y + self._b.get(x) * terms
        return dy @ U.T

    def __repr__(self):
        return f"SeparablePower(dim={self.dim}, powers={sorted(set(self.m.tolist()))})"


@dataclass
class SeparablePowerCase(SeparableCubicCase):
    """A :class:`SeparablePower` system, ``V = |x|^2`` and the exact answers.

    As :class:`SeparableCubicCase`; ``rho_star`` is
    ``min_i (a_i / b_i)^(1 / (m_i - 1))``.

    Attributes
    ----------
    peak : ndarray of shape (dim,)
        Unit direction (original coordinates) of the axis that attains
        ``rho_star``: the global peak of ``Vdot / V`` at ``rho_star`` and above
        (below it a broader vertex can be higher); ``-peak`` is a peak of the same
        height.
    """

    peak: np.ndarray

    def on_peak(self, states, cos=0.9):
        """Whether each state points at the global peak (``|cos| > cos``).

        Parameters
        ----------
        states : array-like of shape (n, dim)
        cos : float, default=0.9

        Returns
        -------
        mask : ndarray of bool of shape (n,)
        """
        X = np.asarray(states, dtype=float)
        norms = np.maximum(np.linalg.norm(X, axis=1), 1e-300)
        return np.abs(X @ self.peak) / norms > cos


def _power_case(a, m, levels, rng):
    """The case of axis levels ``levels`` (``b_i = a_i / levels_i^(m_i - 1)``)."""
    a, m, levels = (np.asarray(v, dtype=float) for v in (a, m, levels))
    n = a.size
    U = _haar_orthogonal(n, rng)
    system = SeparablePower(a, a / levels ** (m - 1), m.astype(int), U=U)
    top = int(np.argmin(levels))
    return SeparablePowerCase(system=system, V=QuadraticLyapunov(np.eye(n)),
                              rho_star=float(levels[top]), peak=U[:, top].copy())


def sharp_peak_case(n, random_state=None, order=4, gap=1.12, rho_star=1.0):
    """One sharp peak of higher order among broad cubic ones, isotropic linear part.

    ``a = 1`` on every axis, so the linearization ``-I`` ranks no direction above
    another and its rays carry no information. One axis (at random) has the power
    ``order`` and the level ``rho_star``: its vertex is the global peak of
    ``Vdot / V``. The others are cubic (``m = 2``) with levels uniform in
    ``[gap, 2 gap] rho_star``: broad, lower peaks. A certificate of a level in
    ``(rho_star, gap rho_star)`` is false, and the broad peaks alone give no hint.

    Parameters
    ----------
    n : int
        State dimension.
    random_state : None, int or numpy.random.RandomState, default=None
        Seeds the levels, the sharp axis and the rotation.
    order : int, default=4
        Power ``m`` of the sharp axis (``dy/dt = -y + b y^(2m - 1)``).
    gap : float, default=1.12
        Lowest level of the broad axes, relative to ``rho_star``.
    rho_star : float, default=1.0

    Returns
    -------
    case : SeparablePowerCase

    Examples
    --------
    >>> from roacert.ground_truth import sharp_peak_case
    >>> case = sharp_peak_case(10, random_state=0)
    >>> case.rho_star, bool(case.exact("sublevel", 1.05) > 0)
    (1.0, True)
    """
    rng = check_random_state(random_state)
    levels = rng.uniform(gap, 2.0 * gap, size=n) * rho_star
    m = np.full(n, 2)
    top = rng.randint(n)
    levels[top], m[top] = rho_star, int(order)
    return _power_case(np.ones(n), m, levels, rng)


def peak_widths_case(n, random_state=None, orders=(2, 3, 4, 5, 6), gap=1.06, rho_star=1.0):
    """Peaks of different widths: one axis per power in ``orders``, the sharpest highest.

    ``a = 1`` on every axis. The axis of the largest power has the level
    ``rho_star``; the other powers' axes have levels ``gap^k rho_star`` (the
    ``k``-th sharpest at ``gap^k``), so the peaks get broader as they get
    lower, and the remaining axes are cubic with levels uniform in
    ``[gap^len(orders), 2 gap^len(orders)] rho_star``.

    Parameters
    ----------
    n : int
        State dimension, at least ``len(orders)``.
    random_state : None, int or numpy.random.RandomState, default=None
    orders : sequence of int, default=(2, 3, 4, 5, 6)
    gap : float, default=1.06
    rho_star : float, default=1.0

    Returns
    -------
    case : SeparablePowerCase
    """
    rng = check_random_state(random_state)
    orders = sorted((int(o) for o in orders), reverse=True)
    if n < len(orders):
        raise ValueError(f"n must be at least len(orders) = {len(orders)}, got {n}.")
    k = len(orders)
    levels = rng.uniform(gap ** k, 2.0 * gap ** k, size=n) * rho_star
    m = np.full(n, 2)
    axes = rng.permutation(n)[:k]
    for j, (axis, order) in enumerate(zip(axes, orders, strict=True)):
        levels[axis], m[axis] = rho_star * gap ** j, order
    return _power_case(np.ones(n), m, levels, rng)


def misleading_rays_case(n, random_state=None, order=4, gap=1.12, rho_star=1.0):
    """The linearization's most dangerous rays point away from the global peak.

    As :func:`sharp_peak_case`, but the linear rates differ: the broad cubic
    axes have ``a`` uniform in ``[0.5, 1]`` (the linearization's slowest, most
    dangerous directions, where the seeded starts go), the sharp axis ``a = 2``
    (the fastest, ranked last by the linearization).

    Parameters
    ----------
    n : int
    random_state : None, int or numpy.random.RandomState, default=None
    order : int, default=4
    gap : float, default=1.12
    rho_star : float, default=1.0

    Returns
    -------
    case : SeparablePowerCase
    """
    rng = check_random_state(random_state)
    levels = rng.uniform(gap, 2.0 * gap, size=n) * rho_star
    a = rng.uniform(0.5, 1.0, size=n)
    m = np.full(n, 2)
    top = rng.randint(n)
    levels[top], m[top], a[top] = rho_star, int(order), 2.0
    return _power_case(a, m, levels, rng)


def load_vdp_reference():
    """Ground truth of the reversed Van der Pol benchmark, shipped with roacert.

    Returns
    -------
    reference : dict
        ``true_roa_area`` (area inside the unstable limit cycle),
        ``quadratic_from_linearisation`` (``P`` and its exact level ``rho_star``)
        and ``candidates``: SOS polynomials (``V_terms`` in the
        :meth:`PolynomialLyapunov.from_terms <roacert.lyapunov.PolynomialLyapunov.from_terms>`
        format) with their exact levels (``grid_exact_rho``).
    """
    text = resources.files("roacert").joinpath("data/vdp_reference.json").read_text()
    return json.loads(text)


def van_der_pol_roa_area(mu=1.0, n_points=100_000):
    """Area of the exact region of attraction of the reversed Van der Pol oscillator.

    The boundary is the unstable limit cycle of ``x1' = -x2``,
    ``x2' = x1 + mu (x1^2 - 1) x2``. Integrating it backwards in time (the
    classical oscillator, whose cycle attracts; DOP853 at ``rtol = atol = 1e-12``)
    settles onto the cycle, one period of which is sampled at ``n_points`` equal
    time steps; the area of that polygon is the shoelace formula
    (:meth:`VanDerPol.roa_area <roacert.systems.VanDerPol.roa_area>`).

    Parameters
    ----------
    mu : float, default=1.0
    n_points : int, default=100000

    Returns
    -------
    area : float
    error : float
        Difference from the polygon of ``n_points // 2`` vertices: the shoelace
        error shrinks as ``n_points^-2``, so this bounds it generously.

    Examples
    --------
    >>> from roacert.ground_truth import van_der_pol_roa_area
    >>> area, error = van_der_pol_roa_area(1.0)
    >>> round(area, 4), error < 1e-6
    (13.7222, True)
    """
    from roacert.systems import VanDerPol

    system = VanDerPol(mu=mu)
    area = system.roa_area(int(n_points))
    return area, abs(area - system.roa_area(int(n_points) // 2))


def simulated_roa_area_2d(system, low, high, n_grid=400, t_end=60.0, dt=0.02):
    """Area of the region of attraction inside a box, by simulation on a grid.

    Each cell centre of an ``n_grid x n_grid`` grid is simulated with RK4; it is
    in the region when it ends within ``1e-3`` of the box's half-width of the
    origin.

    Parameters
    ----------
    system : callable with ``dim = 2``
    low, high : array-like of shape (2,)
        Corners of the box.
    n_grid : int, default=400
    t_end, dt : float, default=60.0, 0.02

    Returns
    -------
    area : float
    error : float
        Half the area of the cells with a neighbour of the other label: the
        error of the count of a boundary that crosses those cells.
    inside : ndarray of shape (n_grid, n_grid), bool
        Labels, ``inside[i, j]`` for ``x2 = y[i]``, ``x1 = x[j]`` (cell centres).
    """
    import torch

    from roacert.lyapunov._zubov import simulate_cost

    low, high = np.asarray(low, dtype=float), np.asarray(high, dtype=float)
    n = int(n_grid)
    h = (high - low) / n
    xs, ys = (low[k] + h[k] * (np.arange(n) + 0.5) for k in range(2))
    X = torch.as_tensor(np.stack(np.meshgrid(xs, ys), -1).reshape(-1, 2))
    conv, _ = simulate_cost(system, X, t_end=t_end, dt=dt,
                            scale=float(np.max(high - low)) / 2.0)
    inside = conv.numpy().reshape(n, n)
    edge = np.zeros_like(inside)
    edge[:, 1:] |= inside[:, 1:] != inside[:, :-1]
    edge[:, :-1] |= inside[:, 1:] != inside[:, :-1]
    edge[1:] |= inside[1:] != inside[:-1]
    edge[:-1] |= inside[1:] != inside[:-1]
    cell = float(h[0] * h[1])
    return float(inside.sum() * cell), 0.5 * float(edge.sum() * cell), inside


def _clip_to_box(polygon, low, high):
    """Sutherland-Hodgman: the part of a simple polygon inside the box ``[low, high]``."""
    P = np.asarray(polygon, dtype=float)
    for k in range(2):
        for bound, keep in ((low[k], np.greater_equal), (high[k], np.less_equal)):
            if not len(P):
                return P
            Q = np.roll(P, 1, axis=0)  # the previous vertex of each
            ins, q_ins = keep(P[:, k], bound), keep(Q[:, k], bound)
            out = []
            for p, q, p_in, q_in in zip(P, Q, ins, q_ins, strict=True):
                if p_in != q_in:  # the edge crosses the line
                    out.append(q + (bound - q[k]) / (p[k] - q[k]) * (p - q))
                if p_in:
                    out.append(p)
            P = np.asarray(out).reshape(-1, 2)
    return P


def _shoelace(P):
    x, y = P[:, 0], P[:, 1]
    return float(0.5 * abs(np.dot(x, np.roll(y, -1)) - np.dot(y, np.roll(x, -1))))


def two_machine_roa_area(low=(-2.0, -3.0), high=(3.0, 1.5), damping=0.5, delta=np.pi / 3,
                         radius=50.0, max_step=0.005):
    """Area of the region of attraction of the two-machine power system inside a box.

    For :class:`~roacert.systems.TwoMachinePower`
    (``x1' = x2``, ``x2' = -damping x2 - (sin(x1 + delta) - sin(delta))``) the
    region of attraction of the origin is bounded by the two branches of the
    stable manifold of the saddle ``(pi - 2 delta, 0)``. Each branch is
    integrated backwards in time from ``1e-8`` along the stable eigenvector
    (DOP853, ``rtol = atol = 1e-12``, steps of at most ``max_step``) until it
    leaves the square ``|x|_inf <= radius``; both leave it on the same side, so
    the branches and the segment between their ends bound a simple polygon (the
    region, up to that square). Its part in the box ``[low, high]`` (polygon
    clipping) has the area of the shoelace formula. The box must lie inside the
    square, and no other saddle's manifold may enter it (true for the default
    box: the next saddles are at ``x1 = pi - 2 delta - 2 pi`` and beyond).

    Parameters
    ----------
    low, high : array-like of shape (2,), default=(-2, -3) and (3, 1.5)
        Corners of the box.
    damping, delta : float, default=0.5 and pi/3
        The system's parameters.
    radius : float, default=50.0
    max_step : float, default=0.005

    Returns
    -------
    area : float
    error : float
        Difference from the polygon of every other vertex: the shoelace error
        shrinks as the square of the vertex spacing, so this bounds it
        generously (about ``1e-4`` for the default box; a grid of 400 x 400
        simulated states, :func:`simulated_roa_area_2d`, agrees to ``3e-4``).

    Examples
    --------
    >>> from roacert.ground_truth import two_machine_roa_area
    >>> area, error = two_machine_roa_area()
    >>> round(area, 3), error < 1e-3
    (9.94, True)
    """
    from scipy.integrate import solve_ivp

    low, high = np.asarray(low, dtype=float), np.asarray(high, dtype=float)
    if np.any(np.abs(np.concatenate([low, high])) >= radius):
        raise ValueError(f"the box must lie inside |x|_inf < radius = {radius}")
    saddle = np.array([np.pi - 2.0 * delta, 0.0])
    jac = np.array([[0.0, 1.0], [-np.cos(saddle[0] + delta), -damping]])
    eigvals, eigvecs = np.linalg.eig(jac)
    stable = eigvecs[:, np.argmin(eigvals.real)].real

    def backwards(t, x):
        return [-x[1], damping * x[1] + np.sin(x[0] + delta) - np.sin(delta)]

    def leaves(t, x):
        return radius - max(abs(x[0]), abs(x[1]))

    leaves.terminal = True
    branches = []
    for sign in (1.0, -1.0):
        sol = solve_ivp(backwards, (0.0, 1e3), saddle + sign * 1e-8 * stable,
                        method="DOP853", rtol=1e-12, atol=1e-12, events=leaves,
                        max_step=max_step)
        if not sol.t_events[0].size:
            raise RuntimeError("a branch of the stable manifold did not leave the square")
        branches.append(sol.y.T)
    ends = [b[-1] for b in branches]
    sides = {(int(np.argmax(np.abs(e))), bool(e[np.argmax(np.abs(e))] > 0)) for e in ends}
    if len(sides) != 1:
        raise RuntimeError("the branches leave the square on different sides: grow radius")
    polygon = np.concatenate([branches[0][::-1], [saddle], branches[1]])
    area = _shoelace(_clip_to_box(polygon, low, high))
    coarse = _shoelace(_clip_to_box(polygon[::2], low, high))
    return area, abs(area - coarse)
