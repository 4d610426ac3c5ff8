"""Quadratic candidates ``V(x) = x^T P x``."""

from __future__ import annotations

import numpy as np
import scipy.linalg

from roacert.exceptions import NotPositiveDefiniteError, SystemShapeError
from roacert.lyapunov._lyapunov_equation import (
    bilinear_transform,
    schur_eigenvalues,
    solve_continuous_lyapunov,
    solve_discrete_lyapunov,
)
from roacert.systems._base import _overrides_call, _TensorCache
from roacert.systems._checks import (
    check_equilibrium,
    check_hurwitz_eigenvalues,
    check_schur,
    check_schur_eigenvalues,
    jacobian_at_origin,
)
from roacert.systems._discrete import is_discrete

__all__ = ["QuadraticLyapunov"]


def _check_spd(P, name="P"):
    """Symmetrise ``P`` and check that it is positive definite."""
    P = np.asarray(P, dtype=np.float64)
    if P.ndim != 2 or P.shape[0] != P.shape[1]:
        raise SystemShapeError(f"{name} must be a square matrix, got shape {P.shape}.")
    if not np.all(np.isfinite(P)):
        raise NotPositiveDefiniteError(f"{name} has non-finite entries.")
    scale = max(np.max(np.abs(P)), np.finfo(float).tiny)
    asym = np.max(np.abs(P - P.T))
    if asym > 1e-10 * scale:
        raise NotPositiveDefiniteError(
            f"{name} must be symmetric; max |{name} - {name}^T| = {asym:.3g}. Pass "
            f"({name} + {name}.T) / 2 (V only sees the symmetric part)."
        )
    P = 0.5 * (P + P.T)
    lam_min = np.linalg.eigvalsh(P)[0]
    if not lam_min > 0:
        raise NotPositiveDefiniteError(
            f"{name} is not positive definite: its smallest eigenvalue is {lam_min:.6g} <= 0, "
            "so V = x^T P x is not positive away from the origin."
        )
    return P


class QuadraticLyapunov:
    """Quadratic Lyapunov candidate ``V(x) = x^T P x``.

    Parameters
    ----------
    P : array-like of shape (dim, dim)
        Symmetric positive definite matrix.

    Attributes
    ----------
    P : ndarray of shape (dim, dim)
        Read-only float64 copy of ``P``.
    dim : int

    Raises
    ------
    NotPositiveDefiniteError
        If ``P`` is not symmetric positive definite.

    See Also
    --------
    QuadraticLyapunov.from_linearization : ``P`` from the Lyapunov equation.

    Examples
    --------
    >>> import torch
    >>> from roacert.lyapunov import QuadraticLyapunov
    >>> V = QuadraticLyapunov([[2.0, 0.0], [0.0, 1.0]])
    >>> V(torch.tensor([[1.0, 1.0]], dtype=torch.float64))
    tensor([3.], dtype=torch.float64)
    """

    def __init__(self, P):
        self._P = _TensorCache(_check_spd(P))
        self.dim = int(self._P.array.shape[0])

    @property
    def P(self):
        """Gram matrix, read-only float64 array of shape (dim, dim)."""
        return self._P.array

    def __call__(self, x):
        return ((x @ self._P.get(x)) * x).sum(dim=-1)

    def quadratic_form(self):
        """Structure hook: ``P`` when ``V(x) = x^T P x`` exactly, else None.

        The sampler's geometry uses it for closed-form values, gradients and an exact
        radial retraction (``V`` is homogeneous of degree 2). A subclass that
        overrides ``__call__`` returns None and is differentiated by autograd.

        Returns
        -------
        P : ndarray of shape (dim, dim) or None
        """
        if _overrides_call(self, QuadraticLyapunov):
            return None
        return self.P

    def hessian_at_origin(self):
        """Hessian of ``V`` at the origin, ``2 P``.

        Returns
        -------
        H : ndarray of shape (dim, dim)
        """
        return 2.0 * np.array(self.P)

    def __repr__(self):
        return f"QuadraticLyapunov(P={np.array2string(self.P, precision=4, threshold=16)})"

    @classmethod
    def from_linearization(cls, system, Q=None, device="cpu"):
        """Quadratic candidate from the Lyapunov equation of the linearization.

        With ``A = df/dx(0)``, solves ``A^T P + P A = -Q``; for a discrete-time
        system (:func:`~roacert.systems.is_discrete`), ``x_{k+1} = F(x_k)`` with
        ``A = dF/dx(0)``, the discrete equation ``A^T P A - P = -Q``. For a
        Hurwitz (discrete: Schur) ``A`` and ``Q`` positive definite, ``P`` is
        positive definite and ``V = x^T P x`` decreases near the origin.

        Parameters
        ----------
        system : callable with attribute ``dim``
        Q : array-like of shape (dim, dim), default=None
            Symmetric positive definite right-hand side; identity if None.
        device : torch.device or str, default="cpu"
            Where the system is evaluated at the origin (that of a system whose
            parameters live on a GPU); the candidate follows its input's device.

        Returns
        -------
        V : QuadraticLyapunov

        Raises
        ------
        NotAnEquilibriumError
            If ``f(0) != 0``.
        NotLocallyStableError
            If ``A`` is not Hurwitz (discrete: not Schur).
        SystemShapeError
            If the system is not written in torch operations on torch tensors.
        """
        check_equilibrium(system, device=device)
        A = jacobian_at_origin(system, device=device)
        n = A.shape[0]
        discrete = is_discrete(system)
        # the eigenvalue check before Q's: an unstable system is the first thing to say
        if discrete:
            try:
                # the Cayley transform B^T of A^T is Hurwitz iff A is Schur: one real
                # Schur form of it gives the check and the Bartels-Stewart solve
                Bt, _ = bilinear_transform(A.T, np.eye(n))
            except np.linalg.LinAlgError:  # A has the eigenvalue -1
                check_schur(A)
                raise
            T, U = scipy.linalg.schur(Bt, output="real")
            mu = schur_eigenvalues(T)
            with np.errstate(divide="ignore", invalid="ignore"):
                check_schur_eigenvalues((1.0 + mu) / (1.0 - mu))
        else:
            # one real Schur form of A^T gives the eigenvalues (the Hurwitz check) and
            # the Bartels-Stewart solve of A^T P + P A = -Q
            T, U = scipy.linalg.schur(A.T, output="real")
            check_hurwitz_eigenvalues(schur_eigenvalues(T))
        Q = np.eye(n) if Q is None else _check_spd(Q, name="Q")
        if Q.shape != (n, n):
            raise SystemShapeError(f"Q must have shape ({n}, {n}), got {Q.shape}.")
        if discrete:
            return cls(solve_discrete_lyapunov(A.T, Q, schur=(T, U)))
        # the solution comes back exactly symmetric
        return cls(solve_continuous_lyapunov(A.T, -Q, schur=(T, U)))
