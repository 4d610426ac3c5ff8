"""The continuous Lyapunov equation ``A X + X A^T = Q`` at Level-3 speed.

The method is Bartels and Stewart's: the real Schur form ``A = U T U^T`` turns
the equation into ``T Y + Y T^T = U^T Q U`` with ``T`` upper quasi-triangular.
LAPACK's ``trsyl``, which :func:`scipy.linalg.solve_continuous_lyapunov` uses
for that triangular equation, works one entry at a time: at ``n = 2000`` on 2
cores scipy's solve took 68 s, of which the Schur form takes about 3 s.
Here the triangular equation is split recursively into halves whose coupling
terms are matrix products (Jonsson and Kågström's recursive blocked algorithms,
ACM TOMS 28, 2002), and ``trsyl`` solves only the blocks of at most ``_BASE``
rows. The arithmetic is that of Bartels-Stewart, reordered.
"""

from __future__ import annotations

import numpy as np
import scipy.linalg
from scipy.linalg.lapack import dtrsyl

__all__ = ["schur_eigenvalues", "solve_continuous_lyapunov", "bilinear_transform",
           "solve_discrete_lyapunov"]

# Triangular blocks up to this size go to LAPACK's trsyl.
_BASE = 96


def _split(T):
    """An index near the middle of ``T`` that does not cut one of its 2x2 blocks."""
    n = T.shape[0]
    k = n // 2
    if T[k, k - 1] != 0.0:  # rows k - 1 and k form a 2x2 block (complex pair)
        k = k + 1 if k + 1 < n else k - 1
    return k


def _trsyl(A, B, C):
    """``A X + X B^T = C`` by LAPACK, for small quasi-triangular ``A`` and ``B``."""
    X, scale, info = dtrsyl(A, B, C, tranb="T")
    if info < 0:  # pragma: no cover - an argument error would be a bug here
        raise RuntimeError(f"LAPACK trsyl: argument {-info} is illegal")
    if info == 1:
        raise np.linalg.LinAlgError(
            "A and -A^T have (nearly) common eigenvalues: the Lyapunov equation is "
            "singular or close to it.")
    return X / scale if scale != 1.0 else X


def _sylvester(A, B, C):
    """``A X + X B^T = C`` for upper quasi-triangular ``A`` (m x m) and ``B`` (n x n)."""
    m, n = C.shape
    if m <= _BASE and n <= _BASE:
        return _trsyl(A, B, C)
    if m >= n:
        # rows: A22 X2 + X2 B^T = C2, then A11 X1 + X1 B^T = C1 - A12 X2
        k = _split(A)
        X2 = _sylvester(A[k:, k:], B, C[k:])
        X1 = _sylvester(A[:k, :k], B, C[:k] - A[:k, k:] @ X2)
        return np.vstack([X1, X2])
    # columns: A X2 + X2 B22^T = C2, then A X1 + X1 B11^T = C1 - X2 B12^T
    k = _split(B)
    X2 = _sylvester(A, B[k:, k:], C[:, k:])
    X1 = _sylvester(A, B[:k, :k], C[:, :k] - X2 @ B[:k, k:].T)
    return np.hstack([X1, X2])


def _triangular_lyapunov(T, F):
    """``T Y + Y T^T = F`` for upper quasi-triangular ``T`` and symmetric ``F``."""
    n = T.shape[0]
    if n <= _BASE:
        return _trsyl(T, T, F)
    k = _split(T)
    T11, T12, T22 = T[:k, :k], T[:k, k:], T[k:, k:]
    Y22 = _triangular_lyapunov(T22, F[k:, k:])
    # (1, 2) block: T11 Y12 + Y12 T22^T = F12 - T12 Y22 (and Y21 = Y12^T)
    Y12 = _sylvester(T11, T22, F[:k, k:] - T12 @ Y22)
    # (1, 1) block: T11 Y11 + Y11 T11^T = F11 - T12 Y12^T - Y12 T12^T
    G = T12 @ Y12.T
    Y11 = _triangular_lyapunov(T11, F[:k, :k] - G - G.T)
    return np.block([[Y11, Y12], [Y12.T, Y22]])


def schur_eigenvalues(T):
    """Eigenvalues of a real Schur form ``T`` (upper quasi-triangular, canonical 2x2 blocks).

    A 1x1 block is a real eigenvalue; a 2x2 block ``[[a, b], [c, a]]`` with
    ``b c < 0`` (LAPACK's standardised form) is the pair ``a +- i sqrt(-b c)``.
    """
    T = np.asarray(T, dtype=np.float64)
    d = np.diag(T).astype(complex)
    sub = np.diag(T, -1)
    # the first row of every 2x2 block: a nonzero subdiagonal entry below it
    first = np.flatnonzero(sub != 0.0)
    im = np.sqrt(np.abs(T[first, first + 1] * sub[first]))
    d[first] += 1j * im
    d[first + 1] -= 1j * im
    return d


def solve_continuous_lyapunov(a, q, schur=None):
    """Solve ``a X + X a^T = q`` for a real square ``a`` and a symmetric ``q``.

    The same equation and the same method (Bartels-Stewart on the real Schur
    form) as :func:`scipy.linalg.solve_continuous_lyapunov`, with the triangular
    stage in matrix products: the results agree to rounding, and at ``n = 2000``
    the solve was 13.8x faster on 2 cores
    (``python -m benchmarks throughput --parts lyapunov``).

    Parameters
    ----------
    a : array-like of shape (n, n)
    q : array-like of shape (n, n)
        Symmetric; only its symmetric part is used.
    schur : tuple (T, U), optional
        The real Schur form ``a = U T U^T`` (:func:`scipy.linalg.schur` with
        ``output="real"``), when the caller has it already.

    Returns
    -------
    x : ndarray of shape (n, n)
        The symmetric solution.

    Raises
    ------
    numpy.linalg.LinAlgError
        If ``a`` and ``-a^T`` share an eigenvalue (no unique solution).
    """
    a = np.asarray(a, dtype=np.float64)
    q = np.asarray(q, dtype=np.float64)
    q = 0.5 * (q + q.T)
    T, U = scipy.linalg.schur(a, output="real") if schur is None else schur
    X = U @ _triangular_lyapunov(T, U.T @ q @ U) @ U.T
    return 0.5 * (X + X.T)


def bilinear_transform(a, q):
    """The continuous equation equivalent to ``a X a^T - X + q = 0`` (Cayley transform).

    With ``b = (a^T - I)(a^T + I)^{-1}`` and ``c = 2 (a + I)^{-1} q (a^T + I)^{-1}``
    the discrete equation is ``b^T X + X b = -c`` (the transform of
    :func:`scipy.linalg.solve_discrete_lyapunov`'s ``method="bilinear"``). The
    eigenvalues ``mu`` of ``b`` and ``lambda`` of ``a`` correspond by
    ``lambda = (1 + mu) / (1 - mu)``: ``a`` is Schur exactly when ``b`` is Hurwitz.

    Returns
    -------
    bt : ndarray of shape (n, n)
        ``b^T``.
    c : ndarray of shape (n, n)

    Raises
    ------
    numpy.linalg.LinAlgError
        If ``a`` has the eigenvalue ``-1``.
    """
    a = np.asarray(a, dtype=np.float64)
    q = np.asarray(q, dtype=np.float64)
    eye = np.eye(a.shape[0])
    inv_at = np.linalg.inv(a.T + eye)
    b = (a.T - eye) @ inv_at
    c = 2.0 * np.linalg.solve(a + eye, q) @ inv_at
    return b.T, 0.5 * (c + c.T)


def solve_discrete_lyapunov(a, q, schur=None):
    """Solve ``a X a^T - X + q = 0`` for a real square ``a`` and a symmetric ``q``.

    The equation of :func:`scipy.linalg.solve_discrete_lyapunov`, by its bilinear
    method (:func:`bilinear_transform`) with the transformed continuous equation
    solved by :func:`solve_continuous_lyapunov`.

    Parameters
    ----------
    a : array-like of shape (n, n)
    q : array-like of shape (n, n)
        Symmetric; only its symmetric part is used.
    schur : tuple (T, U), optional
        The real Schur form of the transformed matrix ``b^T`` when the caller has it.

    Returns
    -------
    x : ndarray of shape (n, n)
        The symmetric solution.
    """
    q = np.asarray(q, dtype=np.float64)
    bt, c = bilinear_transform(a, 0.5 * (q + q.T))
    return solve_continuous_lyapunov(bt, -c, schur=schur)
