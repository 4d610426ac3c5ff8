"""LinearSystem: random dense systems."""

import numpy as np

from roacert.systems import LinearSystem


def test_random_dense_is_hurwitz_and_non_normal():
    M = LinearSystem.random_dense(30, random_state=0).M
    assert np.linalg.eigvals(M).real.max() < 0
    assert np.linalg.norm(M @ M.T - M.T @ M) > 0.1 * np.linalg.norm(M) ** 2 / 30
    M2 = LinearSystem.random_dense(30, random_state=0).M
    np.testing.assert_array_equal(M, M2)
