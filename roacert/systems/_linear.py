"""Linear systems ``dx/dt = M x``, including the paper's dense non-normal benchmark."""

from __future__ import annotations

import numpy as np
from sklearn.utils import check_random_state

from roacert.exceptions import SystemShapeError
from roacert.systems._base import _overrides_call, _TensorCache

__all__ = ["LinearSystem"]


class LinearSystem:
    """Linear system ``dx/dt = M x``.

    Parameters
    ----------
    M : array-like of shape (dim, dim)
        System matrix; stored as a read-only float64 copy.

    Attributes
    ----------
    M : ndarray of shape (dim, dim)
    dim : int

    See Also
    --------
    LinearSystem.random_dense : The dense Hurwitz benchmark of the paper.

    Examples
    --------
    >>> import torch
    >>> from roacert.systems import LinearSystem
    >>> sys = LinearSystem([[-1.0, 2.0], [0.0, -3.0]])
    >>> sys(torch.tensor([[1.0, 1.0]], dtype=torch.float64))
    tensor([[ 1., -3.]], dtype=torch.float64)
    """

    time = "continuous"

    def __init__(self, M):
        M = np.asarray(M, dtype=np.float64)
        if M.ndim != 2 or M.shape[0] != M.shape[1]:
            raise SystemShapeError(f"M must be a square (dim, dim) matrix, got shape {M.shape}.")
        self._M = _TensorCache(M)
        self.dim = int(M.shape[0])

    @property
    def M(self):
        """System matrix, read-only float64 array of shape (dim, dim)."""
        return self._M.array

    def __call__(self, x):
        return x @ self._M.get(x).T

    def linear_part(self):
        """Structure hook: the matrix ``M`` when ``f(x) = M x`` exactly, else None.

        The sampler's geometry (:class:`roacert._region.Region`) uses it to evaluate
        ``Vdot`` and its gradient in closed form for quadratic candidates instead of
        by automatic differentiation. A subclass that overrides ``__call__`` returns
        None, so a changed vector field never takes the closed-form path.

        Returns
        -------
        M : ndarray of shape (dim, dim) or None
        """
        if _overrides_call(self, LinearSystem):
            return None
        return self.M

    def __repr__(self):
        M = np.array2string(self.M, precision=4, threshold=16)
        return f"LinearSystem(dim={self.dim}, M={M})"

    @classmethod
    def random_dense(cls, n, random_state=None, spectrum=(0.5, 2.0), non_normality=0.5):
        """Dense, non-normal Hurwitz system built by an orthogonal transform.

        ``M = U (-D + N) U^T`` where ``D`` is diagonal with entries drawn
        uniformly from ``spectrum``, ``N`` is strictly upper triangular with
        standard normal entries scaled by ``non_normality / sqrt(n)``, and
        ``U`` is a Haar-random orthogonal matrix (QR of a Gaussian matrix with
        the sign fix of Mezzadri, 2007). The eigenvalues of ``M`` are exactly
        ``-diag(D)``; ``N`` makes ``M`` non-normal, so ``||exp(Mt)||`` may grow
        transiently and the identity is not a Lyapunov matrix.

        Parameters
        ----------
        n : int
            State dimension.
        random_state : int, RandomState instance or None, default=None
            Seeds the draw of ``D``, ``N`` and ``U``.
        spectrum : tuple of float, default=(0.5, 2.0)
            Range ``(low, high)``, ``0 < low <= high``, of the decay rates.
        non_normality : float, default=0.5
            Scale of the strictly upper-triangular part; 0 gives a normal
            (symmetric negative definite) matrix.

        Returns
        -------
        system : LinearSystem

        Notes
        -----
        Paper section IV-C ("a densely populated Hurwitz matrix constructed
        via orthogonal transformations"). The spectrum and the non-normal
        part are not specified there; the defaults here are our choice.
        """
        if isinstance(n, bool) or int(n) != n or n < 1:
            raise ValueError(f"n must be a positive integer, got {n!r}.")
        n = int(n)
        low, high = (float(s) for s in spectrum)
        if not 0 < low <= high:
            raise ValueError(f"spectrum must satisfy 0 < low <= high, got {spectrum!r}.")
        if non_normality < 0:
            raise ValueError(f"non_normality must be >= 0, got {non_normality!r}.")
        rng = check_random_state(random_state)
        d = rng.uniform(low, high, size=n)
        N = np.triu(rng.standard_normal((n, n)), k=1) * (non_normality / np.sqrt(n))
        Z = rng.standard_normal((n, n))
        U, R = np.linalg.qr(Z)
        signs = np.sign(np.diag(R))
        signs[signs == 0] = 1.0
        U = U * signs
        # M is similar to the triangular -D + N: its eigenvalues are -d, all negative
        # (an eigenvalue computation here cost seconds at n = 2000 and proved nothing)
        M = U @ (np.diag(-d) + N) @ U.T
        return cls(M)
