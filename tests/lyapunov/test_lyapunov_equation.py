"""The recursive blocked Bartels-Stewart solve of ``A X + X A^T = Q``."""

import numpy as np
import pytest
import scipy.linalg

from roacert.exceptions import NotLocallyStableError
from roacert.lyapunov import QuadraticLyapunov
from roacert.lyapunov import _lyapunov_equation as le
from roacert.systems import LinearSystem


def _stable(n, seed, complex_pairs=False):
    """A dense Hurwitz matrix; with ``complex_pairs`` every eigenvalue is complex."""
    rng = np.random.default_rng(seed)
    if complex_pairs:
        blocks = [np.array([[-a, w], [-w, -a]]) for a, w in
                  zip(rng.uniform(0.2, 2.0, n // 2), rng.uniform(0.5, 3.0, n // 2), strict=True)]
        D = scipy.linalg.block_diag(*blocks)
    else:
        D = np.diag(-rng.uniform(0.5, 2.0, n))
        D += np.triu(rng.standard_normal((n, n)), 1) / np.sqrt(n)
    U, _ = np.linalg.qr(rng.standard_normal((n, n)))
    return U @ D @ U.T


@pytest.mark.parametrize("n, pairs", [(40, False), (97, False), (211, False), (400, False),
                                      (300, True), (258, True)])
def test_solution_matches_scipy_and_solves_the_equation(n, pairs):
    A = _stable(n, n, complex_pairs=pairs)
    rng = np.random.default_rng(1)
    B = rng.standard_normal((n, n))
    Q = B @ B.T / n + 0.1 * np.eye(n)
    X = le.solve_continuous_lyapunov(A, Q)
    X0 = scipy.linalg.solve_continuous_lyapunov(A, Q)
    assert np.array_equal(X, X.T)
    # both are backward stable: residuals at rounding level, solutions equal to
    # rounding times the condition of the equation (moderate for these matrices)
    scale = np.linalg.norm(A) * np.linalg.norm(X) + np.linalg.norm(Q)
    assert np.linalg.norm(A @ X + X @ A.T - Q) <= 1e-13 * scale
    np.testing.assert_allclose(X, X0, rtol=0, atol=1e-11 * np.abs(X0).max())


def test_given_schur_form_is_used_and_gives_the_same_solution():
    A = _stable(150, 3)
    Q = np.eye(150)
    T, U = scipy.linalg.schur(A, output="real")
    X = le.solve_continuous_lyapunov(A, Q, schur=(T, U))
    np.testing.assert_array_equal(X, le.solve_continuous_lyapunov(A, Q))
    # a wrong form gives a wrong answer: the form is what is solved
    X_wrong = le.solve_continuous_lyapunov(A, Q, schur=(T, np.eye(150)))
    assert np.linalg.norm(A @ X_wrong + X_wrong @ A.T - Q) > 1e-3


def test_split_never_cuts_a_two_by_two_block():
    T = np.triu(np.ones((10, 10)))
    assert le._split(T) == 5
    T[5, 4] = -1.0  # rows 4 and 5 form a complex pair: cut after it
    assert le._split(T) == 6
    T2 = np.triu(np.ones((3, 3)))
    T2[1, 0] = -1.0  # k = 1 cuts the pair and k + 1 = 2 is inside: cut after it
    assert le._split(T2) == 2


@pytest.mark.parametrize("n", [11, 2 * le._BASE + 10])
def test_singular_equation_raises(n):
    d = np.linspace(-1.0, 1.0, n)  # holds both 1 and -1: lambda_i + lambda_j = 0
    U, _ = np.linalg.qr(np.random.default_rng(0).standard_normal((n, n)))
    with pytest.raises(np.linalg.LinAlgError, match="singular"):
        le.solve_continuous_lyapunov(U @ np.diag(d) @ U.T, np.eye(n))


def test_schur_eigenvalues_match_a_general_eigensolver():
    rng = np.random.default_rng(4)
    A = rng.standard_normal((120, 120))
    T, _ = scipy.linalg.schur(A, output="real")
    assert np.count_nonzero(np.diag(T, -1)) > 10  # complex pairs present
    got = le.schur_eigenvalues(T)
    ref = np.linalg.eigvals(A)
    # match every eigenvalue to its nearest reference (pairs included)
    dist = np.abs(got[:, None] - ref[None, :]).min(axis=1)
    assert dist.max() < 1e-10 and np.isclose(got.sum(), np.trace(A))
    assert np.allclose(np.sort(got.imag), np.sort(ref.imag), atol=1e-10)


def test_from_linearization_in_high_dimension_and_its_stability_check():
    sysm = LinearSystem.random_dense(300, random_state=2)
    V = QuadraticLyapunov.from_linearization(sysm)
    M, P = sysm.M, V.P
    assert np.linalg.norm(M.T @ P + P @ M + np.eye(300)) < 1e-10 * np.linalg.norm(P)
    with pytest.raises(NotLocallyStableError, match="not Hurwitz"):
        QuadraticLyapunov.from_linearization(LinearSystem(M + 3.0 * np.eye(300)))
