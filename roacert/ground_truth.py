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
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from importlib import resources

import numpy as np
import scipy.linalg
from sklearn.utils import check_random_state

from roacert.lyapunov import QuadraticLyapunov
from roacert.systems import LinearSystem, SeparableCubic

__all__ = [
    "LinearQuadraticCase",
    "linear_quadratic_case",
    "SeparableCubicCase",
    "separable_cubic_case",
    "pencil_max",
    "load_vdp_reference",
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
