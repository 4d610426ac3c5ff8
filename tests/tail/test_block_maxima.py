"""BlockMaxima: rows are blocks, parameters and errors."""

import numpy as np
import pytest
from sklearn.base import clone

from roacert import BlockMaxima, GEVTailEstimator


def test_rows_are_blocks():
    # A 2-D X holds one block of chain results per row; its row maxima are fitted.
    rng = np.random.default_rng(9)
    X = rng.standard_normal((60, 8))
    a = GEVTailEstimator(n_gof_bootstrap=19, random_state=0).fit(X)
    b = GEVTailEstimator(n_gof_bootstrap=19, random_state=0).fit(X.max(axis=1))
    assert a.n_features_in_ == 8 and b.n_features_in_ == 1
    assert a.shape_ == b.shape_ and a.upper_bound_ == b.upper_bound_
    np.testing.assert_allclose(a.score_samples(X), b.score_samples(X.max(axis=1)))


class TestBlockMaxima:
    def test_blocks(self):
        v = np.arange(12.0)
        np.testing.assert_array_equal(BlockMaxima(block_size=4).transform(v), [3, 7, 11])

    def test_params_and_errors(self):
        bm = BlockMaxima(block_size=3)
        assert clone(bm).get_params()["block_size"] == 3
        with pytest.raises(ValueError):
            BlockMaxima(block_size=4).transform(np.arange(3.0))
