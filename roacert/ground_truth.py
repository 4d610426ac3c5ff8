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

__all__ = [
    "LinearQuadraticCase",
    "linear_quadratic_case",
    "SeparableCubicCase",
    "separable_cubic_case",
    "pencil_max",
    "load_vdp_reference",
    "van_der_pol_roa_area",
    "simulated_roa_area_2d",
    "map_pencil_max",
    "discrete_linear_quadratic_case",
    "ScaledNormalMap",
    "ScaledNormalMapCase",
    "scaled_normal_map_case",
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
            ``{V = rho}``, that is ``2 max_i(b_i rho^2 - a_i rho)``.
        rho : float

        Returns
        -------
        value : float
            Negative exactly when ``rho < rho_star``.
        """
        _check_region(region)
        a, b = self.system.a, self.system.b
        if region == "sublevel":
            return float(2.0 * np.max(b * rho - a))
        return float(2.0 * np.max(b * rho ** 2 - a * rho))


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
