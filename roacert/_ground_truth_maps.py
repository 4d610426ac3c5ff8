"""Discrete-time maps whose certified answer is known exactly (re-exported by ground_truth).

Linear maps with quadratic candidates
    For ``x_{k+1} = A x_k`` and ``V(x) = x^T P x`` the one-step difference is
    ``V(A x) - V(x) = x^T W x`` with ``W = A^T P A - P``, so the decrease ratio
    ``r = (V(F(x)) - V(x)) / V(x)`` has supremum ``lambda_max(W, P)`` on every
    ``{0 < V <= rho}`` (along the pencil's top eigenvector, at every scale).

Radially scaled normal maps with ``V = |x|^2``
    ``F(x) = (1 + b |x|^2) Q diag(a) Q^T x`` (``Q`` orthogonal, ``b > 0``,
    ``a_max = max_i |a_i| < 1``): with ``z = Q^T x``, ``|z| = |x|`` and
    ``V(F(x)) = (1 + b |x|^2)^2 |diag(a) z|^2``, so
    ``r(x) = (1 + b s)^2 |diag(a) z|^2 / |z|^2 - 1`` with ``s = |x|^2``. The
    direction factor ranges over ``[a_min^2, a_max^2]`` independently of ``s``
    (its maximum along the ``Q`` column of ``a_max``) and ``(1 + b s)^2`` increases
    with ``s``, so ``sup r`` on ``{0 < V <= rho}`` is ``a_max^2 (1 + b rho)^2 - 1``,
    attained on ``V = rho``. The margin condition ``sup r + kappa < 0`` holds
    exactly for ``rho < rho_star(kappa) = (sqrt(1 - kappa) / a_max - 1) / b``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.linalg
import torch
from sklearn.utils import check_random_state

from roacert.lyapunov import QuadraticLyapunov
from roacert.systems import DiscreteSystem, LinearSystem, discretize

__all__ = ["map_pencil_max", "discrete_linear_quadratic_case", "ScaledNormalMap",
           "ScaledNormalMapCase", "scaled_normal_map_case"]


def map_pencil_max(A, P):
    """``lambda_max(A^T P A - P, P)``: the exact supremum of the decrease ratio of ``A x``.

    Parameters
    ----------
    A : array-like of shape (n, n)
        Matrix of the linear map ``x_{k+1} = A x_k``.
    P : array-like of shape (n, n)
        Symmetric positive definite matrix of ``V(x) = x^T P x``.

    Returns
    -------
    ratio_max : float
        Supremum of ``(V(A x) - V(x)) / V(x)`` over ``x != 0``.

    Examples
    --------
    >>> import numpy as np
    >>> from roacert.ground_truth import map_pencil_max
    >>> round(map_pencil_max(0.5 * np.eye(2), np.eye(2)), 12)
    -0.75
    """
    A = np.asarray(A, dtype=float)
    P = np.asarray(P, dtype=float)
    W = A.T @ P @ A - P
    return float(scipy.linalg.eigh(0.5 * (W + W.T), P, eigvals_only=True)[-1])


def discrete_linear_quadratic_case(n, random_state=None, dt=0.2):
    """The RK4 step of a dense non-normal linear flow, with its discrete Lyapunov candidate.

    The flow is :meth:`LinearSystem.random_dense
    <roacert.systems.LinearSystem.random_dense>`, the map its
    :func:`~roacert.systems.discretize` step (``"rk4"``, Schur for the default
    ``dt``), and ``V = x^T P x`` solves ``A^T P A - P = -Q`` with
    ``Q = B B^T / n + 0.1 I``.

    Parameters
    ----------
    n : int
        State dimension.
    random_state : None, int or numpy.random.RandomState, default=None
    dt : float, default=0.2

    Returns
    -------
    case : LinearQuadraticCase
        ``system`` (a :class:`~roacert.systems.DiscreteSystem` with
        ``linear_part()``), ``V`` and ``ratio_max``, the exact supremum of the
        decrease ratio (negative: every level is certifiable; only its
        ``"sublevel"`` answer applies to a map).

    Examples
    --------
    >>> from roacert.ground_truth import discrete_linear_quadratic_case
    >>> case = discrete_linear_quadratic_case(4, random_state=0)
    >>> bool(-1 < case.ratio_max < 0)
    True
    """
    from roacert.ground_truth import LinearQuadraticCase

    rng = check_random_state(random_state)
    flow = LinearSystem.random_dense(n, random_state=rng.randint(2**31 - 1))
    system = discretize(flow, dt, method="rk4")
    B = rng.standard_normal((n, n))
    Q = B @ B.T / n + 0.1 * np.eye(n)
    V = QuadraticLyapunov.from_linearization(system, Q=Q)
    return LinearQuadraticCase(system=system, V=V,
                               ratio_max=map_pencil_max(system.linear_part(), V.P))


class ScaledNormalMap:
    """The map ``F(x) = (1 + b |x|^2) Q diag(a) Q^T x`` (module docstring: its exact answers).

    Parameters
    ----------
    a : array-like of shape (n,)
        Eigenvalues of the linear part ``A = Q diag(a) Q^T``.
    b : float
        Strength of the radial growth, positive.
    Q : array-like of shape (n, n)
        Orthogonal matrix.
    """

    def __init__(self, a, b, Q):
        self.a = np.asarray(a, dtype=float)
        self.b = float(b)
        self.Q = np.asarray(Q, dtype=float)
        self.A = (self.Q * self.a) @ self.Q.T

    def __call__(self, x):
        A = torch.as_tensor(self.A, dtype=x.dtype, device=x.device)
        return (1.0 + self.b * (x * x).sum(dim=1, keepdim=True)) * (x @ A.T)

    def __repr__(self):
        a_max = np.max(np.abs(self.a))
        return f"ScaledNormalMap(n={self.a.size}, a_max={a_max:.4g}, b={self.b:g})"


@dataclass
class ScaledNormalMapCase:
    """A radially scaled normal map, ``V = |x|^2`` and the exact answers.

    Attributes
    ----------
    system : DiscreteSystem
        ``F`` of :class:`ScaledNormalMap` (no ``linear_part()``: it is nonlinear).
    V : QuadraticLyapunov
        ``V(x) = x^T x``.
    a_max : float
        ``max_i |a_i|``.
    b : float
    """

    system: DiscreteSystem
    V: QuadraticLyapunov
    a_max: float
    b: float

    def sup_ratio(self, rho):
        """Exact ``sup (V(F(x)) - V(x)) / V(x)`` on ``{0 < V <= rho}``.

        ``a_max^2 (1 + b rho)^2 - 1``.
        """
        return float(self.a_max ** 2 * (1.0 + self.b * rho) ** 2 - 1.0)

    def rho_star(self, kappa=0.0):
        """The largest level certifiable with margin ``kappa`` (the supremum of those certified).

        ``(sqrt(1 - kappa) / a_max - 1) / b``; 0 when ``kappa >= 1 - a_max^2``.
        """
        if kappa >= 1.0 - self.a_max ** 2:
            return 0.0
        return float((np.sqrt(1.0 - kappa) / self.a_max - 1.0) / self.b)


def scaled_normal_map_case(n, random_state=None, a_max=0.8, b=1.0):
    """Random :class:`ScaledNormalMap` of dimension ``n`` with ``V = |x|^2``.

    Parameters
    ----------
    n : int
    random_state : None, int or numpy.random.RandomState, default=None
        Seeds the eigenvalues (uniform in ``(-a_max, a_max)``, one of them
        ``a_max``) and the Haar rotation ``Q``.
    a_max : float, default=0.8
        Spectral radius of the linear part, in ``(0, 1)``.
    b : float, default=1.0

    Returns
    -------
    case : ScaledNormalMapCase

    Examples
    --------
    >>> from roacert.ground_truth import scaled_normal_map_case
    >>> case = scaled_normal_map_case(3, random_state=0)
    >>> round(case.rho_star(), 6), round(case.sup_ratio(case.rho_star()), 12)
    (0.25, 0.0)
    """
    from roacert.systems._separable import _haar_orthogonal

    rng = check_random_state(random_state)
    a = rng.uniform(-a_max, a_max, size=n)
    a[rng.randint(n)] = a_max
    F = ScaledNormalMap(a, b, _haar_orthogonal(n, rng))
    return ScaledNormalMapCase(system=DiscreteSystem(F, dim=n, name=repr(F)),
                               V=QuadraticLyapunov(np.eye(n)), a_max=float(a_max),
                               b=float(b))
