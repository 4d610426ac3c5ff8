"""Rotated separable cubic systems: a nonlinear family with an exact answer in any dimension."""

from __future__ import annotations

import numpy as np
from sklearn.utils import check_random_state

from roacert.exceptions import SystemShapeError
from roacert.systems._base import _TensorCache

__all__ = ["SeparableCubic"]


def _haar_orthogonal(n, rng):
    Z = rng.standard_normal((n, n))
    U, R = np.linalg.qr(Z)
    signs = np.sign(np.diag(R))
    signs[signs == 0] = 1.0
    return U * signs


class SeparableCubic:
    """``x = U y`` with ``dy_i/dt = -a_i y_i + b_i y_i^3``: dense, nonlinear, exactly solvable.

    In the rotated coordinates ``y = U^T x`` the system decouples, so its region of
    attraction is the rotated box ``|y_i| < sqrt(a_i / b_i)``; in ``x`` the vector
    field ``f(x) = U (-a * y + b * y**3)`` is dense in every coordinate.

    Parameters
    ----------
    a : array-like of shape (dim,)
        Linear decay rates, all positive.
    b : array-like of shape (dim,)
        Cubic coefficients, all positive (destabilising).
    U : array-like of shape (dim, dim), default=None
        Orthogonal rotation; ``None`` is the identity.

    Attributes
    ----------
    dim : int
    a, b : ndarray of shape (dim,)
    U : ndarray of shape (dim, dim)

    Notes
    -----
    With ``V(x) = |x|^2 = |y|^2`` and ``s_i = y_i^2``, ``Vdot = 2 sum(-a_i s_i + b_i s_i^2)``
    is convex in ``s`` on the simplex ``sum(s) = rho``, so its maximum on
    ``{V = rho}`` is at a vertex: ``2 max_i(b_i rho^2 - a_i rho)``, and the supremum
    of ``Vdot / V`` on ``{0 < V <= rho}`` is ``2 max_i(b_i rho - a_i)``. The largest
    certifiable level is ``min_i a_i / b_i``. See
    :func:`roacert.ground_truth.separable_cubic_case`.
    """

    time = "continuous"

    def __init__(self, a, b, U=None):
        a = np.asarray(a, dtype=np.float64).ravel()
        b = np.asarray(b, dtype=np.float64).ravel()
        if a.shape != b.shape or a.size == 0:
            raise SystemShapeError(f"a and b must have the same length >= 1, got {a.shape}, "
                                   f"{b.shape}.")
        if not (np.all(np.isfinite(a)) and np.all(np.isfinite(b))):
            raise ValueError(f"a and b must be finite, got a = {a}, b = {b}.")
        if np.any(a <= 0) or np.any(b <= 0):
            raise ValueError("a and b must be positive: a for a stable origin, b for a "
                             "bounded region of attraction.")
        n = a.size
        U = np.eye(n) if U is None else np.asarray(U, dtype=np.float64)
        if U.shape != (n, n) or not np.allclose(U.T @ U, np.eye(n), atol=1e-10):
            raise ValueError(f"U must be an orthogonal ({n}, {n}) matrix.")
        self.dim = int(n)
        self._a = _TensorCache(a)
        self._b = _TensorCache(b)
        self._U = _TensorCache(U)

    a = property(lambda self: self._a.array, doc="Linear decay rates.")
    b = property(lambda self: self._b.array, doc="Cubic coefficients.")
    U = property(lambda self: self._U.array, doc="Rotation ``x = U y``.")

    def __call__(self, x):
        U = self._U.get(x)
        y = x @ U
        dy = -self._a.get(x) * y + self._b.get(x) * y ** 3
        return dy @ U.T

    def __repr__(self):
        return f"SeparableCubic(dim={self.dim})"

    @classmethod
    def random(cls, n, random_state=None, a_range=(0.5, 2.0), level_range=(1.0, 3.0)):
        """Random rotation, decay rates ``a`` and per-axis exact levels ``a_i / b_i``.

        Parameters
        ----------
        n : int
            State dimension.
        random_state : int, RandomState instance or None, default=None
        a_range : tuple of float, default=(0.5, 2.0)
            Range of the decay rates ``a_i``.
        level_range : tuple of float, default=(1.0, 3.0)
            Range of the per-axis levels ``a_i / b_i``; the exact largest level of
            ``V = |x|^2`` is their minimum.

        Returns
        -------
        system : SeparableCubic
        """
        if isinstance(n, bool) or int(n) != n or n < 1:
            raise ValueError(f"n must be a positive integer, got {n!r}.")
        n = int(n)
        rng = check_random_state(random_state)
        a = rng.uniform(*a_range, size=n)
        levels = rng.uniform(*level_range, size=n)
        return cls(a, a / levels, U=_haar_orthogonal(n, rng))
