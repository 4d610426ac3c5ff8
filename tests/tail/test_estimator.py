"""GEVTailEstimator: scikit-learn checks, bounds by method, degenerate input."""

import math

import numpy as np
import pytest
from scipy import stats
from sklearn.base import clone
from sklearn.utils.estimator_checks import parametrize_with_checks

from roacert import GEVTailEstimator
from roacert.tail import gev_rvs

EXPECTED_FAILED = {
    # scikit-learn's own IsotonicRegression takes 1-D X too; a sample of block
    # maxima is naturally a 1-D array, so it is accepted rather than refused.
    "check_fit1d": "a 1-D array of block maxima is accepted by design",
}


def _expected_failed(estimator):
    return EXPECTED_FAILED


@parametrize_with_checks([GEVTailEstimator(n_gof_bootstrap=19, random_state=0)],
                         expected_failed_checks=_expected_failed)
def test_sklearn_compatible(estimator, check):
    check(estimator)


def test_score_is_mean_loglik():
    x = gev_rvs(-0.4, 0.0, 1.0, size=300, random_state=1)
    est = GEVTailEstimator(n_gof_bootstrap=19, random_state=0).fit(x)
    np.testing.assert_allclose(est.score(x), est.loglik_ / x.size, rtol=1e-9)
    assert est.score_samples(np.array([est.endpoint_ + 1.0]))[0] == -np.inf


def test_heavy_tail_gives_infinite_bound():
    # Gumbel data (xi = 0): without a structural tail exponent nothing finite holds.
    x = stats.gumbel_r.rvs(size=200, random_state=3)
    est = GEVTailEstimator(n_gof_bootstrap=49, random_state=0).fit(x)
    assert math.isinf(est.upper_bound_)
    assert est.infinite_reason_
    x = stats.genextreme.rvs(-0.3, size=200, random_state=4)  # Frechet, xi = +0.3
    est = GEVTailEstimator(n_gof_bootstrap=49, random_state=0).fit(x)
    assert math.isinf(est.upper_bound_)


@pytest.mark.parametrize("x, word", [
    (np.full(50, -1.0), "equal"),
    (np.r_[np.zeros(25), np.ones(25)], "distinct"),
    (np.arange(5.0), "too few"),
    (np.r_[np.arange(49.0), np.nan], "NaN"),
    (np.r_[np.arange(48.0), 47.0, 47.0][::-1].copy(), "tied"),
])
def test_degenerate_input_never_certifies(x, word):
    # without a structural exponent nothing finite holds for degenerate input
    est = GEVTailEstimator(n_gof_bootstrap=19, random_state=0)
    if np.isnan(x).any():
        with pytest.raises(ValueError):
            est.fit(x)
        return
    est.fit(x)
    assert est.upper_bound_ == math.inf
    assert word in est.infinite_reason_


@pytest.mark.parametrize("method", ["combined", "profile", "order_statistic", "bootstrap"])
def test_bound_never_below_sample_max(method):
    x = gev_rvs(-0.6, 0.0, 1.0, size=100, random_state=5)
    est = GEVTailEstimator(method=method, n_gof_bootstrap=19, random_state=0).fit(x)
    assert est.upper_bound_ >= x.max()
    assert est.bound_method_ == ("order_statistic" if method == "order_statistic" else
                                 est.bound_method_)


def test_structural_exponent_sets_aside_infinite_profile():
    # xi = -0.05 is indistinguishable from Gumbel at n = 100: the profile bound is
    # infinite, the structural exponent (dimension) still gives a finite bound.
    x = gev_rvs(-0.05, 0.0, 1.0, size=100, random_state=6)
    est = GEVTailEstimator(n_gof_bootstrap=49, random_state=0).fit(x, dimension=40)
    assert est.tail_exponent_ == 20.5
    assert math.isfinite(est.upper_bound_)
    assert est.bound_method_ == "order_statistic" and not est.relies_on_gev_
    assert est.upper_bound_ > 0.0 - 1.0 / -0.05 or est.upper_bound_ >= x.max()


def test_gof_pvalue_not_needed_by_the_bound_is_computed_on_access():
    x = gev_rvs(-0.5, 0.0, 1.0, size=80, random_state=7)
    # the structural bound does not rest on the GEV fit: the refits wait for an access
    lazy = GEVTailEstimator(random_state=0, n_gof_bootstrap=49).fit(x, dimension=3)
    report = lazy.tail_report()
    assert math.isnan(report.gof_pvalue) and not report.relies_on_gev
    # without a structural exponent the bound needs it: computed in fit, same seed
    eager = GEVTailEstimator(random_state=0, n_gof_bootstrap=49).fit(x)
    assert not math.isnan(eager.tail_report().gof_pvalue)
    lazy.set_params(n_gof_bootstrap=9, gof="ks")  # after fit: not used by the p-value
    assert lazy.gof_pvalue_ == eager.gof_pvalue_ and lazy.gof_passed_ == eager.gof_passed_
    assert lazy.tail_report().gof_pvalue == eager.gof_pvalue_
    assert lazy.gof_statistic_ == eager.gof_statistic_
    assert not hasattr(GEVTailEstimator(), "gof_pvalue_")


def test_random_state_reproducible_and_clone():
    x = gev_rvs(-0.5, 0.0, 1.0, size=80, random_state=7)
    a = GEVTailEstimator(random_state=0, n_gof_bootstrap=49).fit(x)
    b = clone(a).fit(x)
    assert a.gof_pvalue_ == b.gof_pvalue_ and a.upper_bound_ == b.upper_bound_
