"""Local checks at the origin: equilibrium, linearization and its stability."""

from __future__ import annotations

import numpy as np
import torch

from roacert.exceptions import NotAnEquilibriumError, NotLocallyStableError, SystemShapeError
from roacert.systems._autograd import checked_output, jacobian_rows

__all__ = ["jacobian_at_origin", "check_equilibrium", "check_hurwitz",
           "lyapunov_proves_hurwitz", "check_schur", "lyapunov_proves_schur"]


def _system_dim(system):
    dim = getattr(system, "dim", None)
    if dim is None or isinstance(dim, bool) or int(dim) != dim or dim < 1:
        raise SystemShapeError(
            f"{system!r} has no positive integer attribute `dim`; give the system a `dim` "
            "attribute equal to its state dimension."
        )
    return int(dim)


# Up to this dimension the Jacobian is taken one row per backward pass by default
_ROW_BY_ROW_MAX_DIM = 256


def jacobian_at_origin(system, dtype=torch.float64, device="cpu", chunk=None):
    """Jacobian ``A = df/dx(0)`` of the vector field (or the map) at the origin.

    Parameters
    ----------
    system : callable with attribute ``dim``
        Maps ``(batch, dim)`` tensors to ``(batch, dim)`` tensors: a vector field
        ``f`` or a discrete-time map ``F``.
    dtype : torch.dtype, default=torch.float64
        Precision in which the Jacobian is taken by autograd.
    device : torch.device or str, default="cpu"
        Device of the origin the system is evaluated at (that of a system whose
        parameters live on a GPU).
    chunk : int, default=None
        Rows taken per batched vector-Jacobian product (one backward pass under
        ``vmap`` each). None: one plain backward pass per row up to ``dim = 256``
        (so small systems keep the rounding they always had), above that chunks
        whose cotangents hold at most ``2**22`` entries.

    Returns
    -------
    A : ndarray of shape (dim, dim)
        ``A[i, j] = d f_i / d x_j`` at ``x = 0``, float64. For a
        :class:`~roacert.systems.LinearSystem` (or a
        :class:`~roacert.systems.DiscreteSystem` of one) this is its matrix (unless
        a subclass overrides ``__call__``: then autograd's).

    Raises
    ------
    SystemShapeError
        If the system does not return a torch tensor of ``dim`` values at the
        origin, or its output does not depend on its input through autograd.
    """
    from roacert.systems._discrete import DiscreteSystem
    from roacert.systems._linear import LinearSystem

    # the matrix only where it is what the system computes (not for a subclass
    # that overrides __call__)
    linear = isinstance(system, (LinearSystem, DiscreteSystem))
    M = system.linear_part() if linear else None
    if M is not None:
        return np.array(M, dtype=np.float64)
    dim = _system_dim(system)
    x0 = torch.zeros(1, dim, dtype=dtype, device=device, requires_grad=True)
    y = checked_output(system, x0, dim, "the system")
    if chunk is None and dim <= _ROW_BY_ROW_MAX_DIM:
        chunk = 1
    A = jacobian_rows(y, x0, chunk=chunk)
    return A.detach().cpu().numpy().astype(np.float64).reshape(dim, dim)


# Largest accepted max_i |f_i(0)| (float64): the fit's check and the public one
EQUILIBRIUM_ATOL = 1e-9


def check_equilibrium(system, atol=EQUILIBRIUM_ATOL, dtype=torch.float64, device="cpu"):
    """Check that the origin is an equilibrium, ``f(0) = 0``.

    Parameters
    ----------
    system : callable with attribute ``dim``
    atol : float, default=1e-9
        Largest accepted ``max_i |f_i(0)|`` (the tolerance of
        :meth:`ROACertifier.fit`'s own check).
    dtype : torch.dtype, default=torch.float64
    device : torch.device or str, default="cpu"
        Device of the origin the system is evaluated at (that of a system whose
        parameters live on a GPU).

    Returns
    -------
    f0 : ndarray of shape (dim,)
        The value ``f(0)``.

    Raises
    ------
    NotAnEquilibriumError
        If ``max_i |f_i(0)| > atol``.
    """
    dim = _system_dim(system)
    with torch.no_grad():
        f0 = system(torch.zeros(1, dim, dtype=dtype, device=device))
    if not isinstance(f0, torch.Tensor):
        raise SystemShapeError(
            f"system(zeros(1, {dim})) returned {type(f0).__module__}.{type(f0).__name__}, "
            "not a torch.Tensor: the system must be written with torch operations on torch "
            "tensors (torch.sin, not np.sin), so that autograd can differentiate it.")
    f0 = np.asarray(f0.detach().cpu().numpy(), dtype=np.float64).reshape(-1)
    if f0.shape != (dim,):
        raise SystemShapeError(
            f"system(zeros(1, {dim})) returned {f0.size} values; it must return a "
            f"(1, {dim}) tensor."
        )
    if not np.all(np.isfinite(f0)) or np.max(np.abs(f0)) > atol:
        raise NotAnEquilibriumError(
            f"The origin is not an equilibrium: f(0) = {np.array2string(f0, precision=6)} "
            f"(max |f_i(0)| = {np.max(np.abs(f0)):.3g} > atol = {atol:.3g}). Shift the state "
            "so that the equilibrium to certify sits at x = 0."
        )
    return f0


def check_hurwitz(A):
    """Check that every eigenvalue of ``A`` has a negative real part.

    Parameters
    ----------
    A : array-like of shape (dim, dim)

    Returns
    -------
    eigvals : ndarray of shape (dim,)
        The eigenvalues of ``A`` (complex).

    Raises
    ------
    NotLocallyStableError
        If some eigenvalue has a real part ``>= 0`` (the message names the one
        with the largest real part), or ``A`` is not finite.
    """
    return check_hurwitz_eigenvalues(np.linalg.eigvals(_finite_jacobian(A)))


def _finite_jacobian(A):
    """``A`` as a float64 array, checked square and finite (NotLocallyStableError)."""
    A = np.asarray(A, dtype=np.float64)
    if A.ndim != 2 or A.shape[0] != A.shape[1]:
        raise SystemShapeError(f"A must be a square matrix, got shape {A.shape}.")
    if not np.all(np.isfinite(A)):
        i, j = np.argwhere(~np.isfinite(A))[0]
        raise NotLocallyStableError(
            f"the Jacobian at the origin is not finite (A[{i}, {j}] = {A[i, j]}), so its "
            "stability is unknown: autograd gives NaN for functions that are not "
            "differentiable at 0 as written (sqrt(x**2 + ...) for |x|, say); write f so "
            "that its derivative at the origin is defined.")
    return A


def check_schur(A):
    """Check that every eigenvalue of ``A`` lies strictly inside the unit circle.

    The discrete-time counterpart of :func:`check_hurwitz`: the fixed point of
    ``x_{k+1} = F(x_k)`` is locally exponentially stable if the spectral radius of
    ``A = dF/dx(0)`` is below 1.

    Parameters
    ----------
    A : array-like of shape (dim, dim)

    Returns
    -------
    eigvals : ndarray of shape (dim,)
        The eigenvalues of ``A`` (complex).

    Raises
    ------
    NotLocallyStableError
        If some eigenvalue has modulus ``>= 1`` (the message names the one of
        largest modulus), or ``A`` is not finite.
    """
    return check_schur_eigenvalues(np.linalg.eigvals(_finite_jacobian(A)))


def check_schur_eigenvalues(eigvals):
    """:func:`check_schur` on eigenvalues already known.

    Returns ``eigvals``; raises :class:`NotLocallyStableError` as
    :func:`check_schur` does.
    """
    eigvals = np.asarray(eigvals)
    worst = eigvals[np.argmax(np.abs(eigvals))]
    if not np.isfinite(worst) or abs(worst) >= 1:
        raise NotLocallyStableError(
            f"The linearization at the origin is not Schur: eigenvalue {worst:.6g} has "
            f"modulus {abs(worst):.6g} >= 1, so the fixed point is not locally "
            "exponentially stable. roacert needs a Schur linearization of a discrete-time "
            "map: a region of attraction may still exist (stability through the nonlinear "
            "terms), but no quadratic candidate comes from the linearization, and the "
            "certificate rests on it near the origin."
        )
    return eigvals


def _definite_with_margin(M, margin):
    """Whether ``M - margin I`` has a Cholesky factor (``M`` symmetric)."""
    try:
        np.linalg.cholesky(M - margin * np.eye(M.shape[0]))
    except np.linalg.LinAlgError:
        return False
    return True


def lyapunov_proves_hurwitz(A, P):
    """Whether ``P`` is a Lyapunov matrix of ``A``, which proves ``A`` Hurwitz.

    Lyapunov's theorem: if ``P`` is positive definite and ``A^T P + P A`` negative
    definite, every eigenvalue of ``A`` has a negative real part. Both are checked
    by Cholesky factorisations of the matrices shifted by a margin above their
    rounding error (``4 (n + 2) eps`` times the Frobenius norms of the products),
    so ``True`` is a proof up to that margin. ``False`` proves nothing: ``A`` may
    still be Hurwitz with another ``P`` (use :func:`check_hurwitz`).

    It costs one matrix product and two Cholesky factorisations: 0.37 s against
    2.3 s for the eigenvalues of :func:`check_hurwitz` at ``n = 2000`` on 2 cores.

    Parameters
    ----------
    A : array-like of shape (dim, dim)
    P : array-like of shape (dim, dim)
        Symmetric candidate, e.g. half the Hessian at the origin of a Lyapunov
        candidate ``V`` (its symmetric part is used).

    Returns
    -------
    bool
    """
    A, P = _square_pair(A, P)
    if not (np.all(np.isfinite(A)) and np.all(np.isfinite(P))):
        return False
    n = A.shape[0]
    P = 0.5 * (P + P.T)
    G = A.T @ P
    S = G + G.T  # A^T P + P A, exactly symmetric
    unit = 4.0 * (n + 2) * np.finfo(np.float64).eps
    norm_p = np.linalg.norm(P)
    return bool(norm_p > 0
                and _definite_with_margin(P, unit * norm_p)
                and _definite_with_margin(-S, unit * (2.0 * np.linalg.norm(A) * norm_p
                                                      + np.linalg.norm(S))))


def lyapunov_proves_schur(A, P):
    """Whether ``P`` is a discrete Lyapunov matrix of ``A``, which proves ``A`` Schur.

    Stein's theorem: if ``P`` is positive definite and ``A^T P A - P`` negative
    definite, every eigenvalue of ``A`` lies inside the unit circle. Checked by
    Cholesky factorisations with the rounding margins of
    :func:`lyapunov_proves_hurwitz`, so ``True`` is a proof up to that margin and
    ``False`` proves nothing (use :func:`check_schur`).

    Parameters
    ----------
    A : array-like of shape (dim, dim)
    P : array-like of shape (dim, dim)
        Symmetric candidate (its symmetric part is used).

    Returns
    -------
    bool
    """
    A, P = _square_pair(A, P)
    if not (np.all(np.isfinite(A)) and np.all(np.isfinite(P))):
        return False
    n = A.shape[0]
    P = 0.5 * (P + P.T)
    G = A.T @ P @ A
    S = 0.5 * (G + G.T) - P  # A^T P A - P
    unit = 4.0 * (n + 2) * np.finfo(np.float64).eps
    norm_p = np.linalg.norm(P)
    return bool(norm_p > 0
                and _definite_with_margin(P, unit * norm_p)
                and _definite_with_margin(-S, unit * (np.linalg.norm(A) ** 2 * norm_p
                                                      + np.linalg.norm(S))))


def _square_pair(A, P):
    A = np.asarray(A, dtype=np.float64)
    P = np.asarray(P, dtype=np.float64)
    if A.ndim != 2 or A.shape[0] != A.shape[1] or P.shape != A.shape:
        raise SystemShapeError(
            f"A and P must be square matrices of one shape, got {A.shape} and {P.shape}.")
    return A, P


def check_hurwitz_eigenvalues(eigvals):
    """:func:`check_hurwitz` on eigenvalues already known (e.g. from a Schur form).

    Returns ``eigvals``; raises :class:`NotLocallyStableError` as
    :func:`check_hurwitz` does.
    """
    worst = eigvals[np.argmax(eigvals.real)]
    if not np.isfinite(worst) or worst.real >= 0:
        raise NotLocallyStableError(
            f"The linearization at the origin is not Hurwitz: eigenvalue {worst:.6g} has real "
            f"part {worst.real:.6g} >= 0, so the origin is not locally exponentially stable. "
            "roacert needs a Hurwitz linearization: a region of attraction may still exist "
            "(stability through the nonlinear terms, such as dx2/dt = -x1^3 - x2), but no "
            "quadratic candidate comes from the linearization, and the certificate rests on "
            "it near the origin."
        )
    return eigvals
