"""GEV tail estimator: sign convention, parameter recovery, bounds, degenerate input."""

import math

import numpy as np
import pytest
from scipy import stats
from sklearn.base import clone
from sklearn.utils.estimator_checks import parametrize_with_checks

from roacert import BlockMaxima, GEVTailEstimator
from roacert.tail import gev_cdf, gev_fit, gev_logpdf, gev_rvs, order_statistic_bound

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


@pytest.mark.parametrize("xi", [-0.3, -0.7])
def test_sign_convention_matches_scipy(xi):
    # Coles xi is scipy's -c: same density, same cdf, same endpoint.
    x = np.linspace(-2, 3, 41)
    c = -xi
    np.testing.assert_allclose(gev_logpdf(x, xi, 0.2, 1.3),
                               stats.genextreme.logpdf(x, c, loc=0.2, scale=1.3), atol=1e-10)
    np.testing.assert_allclose(gev_cdf(x, xi, 0.2, 1.3),
                               stats.genextreme.cdf(x, c, loc=0.2, scale=1.3), atol=1e-12)
    endpoint_scipy = stats.genextreme.support(c, loc=0.2, scale=1.3)[1]
    assert math.isclose(0.2 - 1.3 / xi, endpoint_scipy, rel_tol=1e-12)


@pytest.mark.parametrize("xi", [-0.2, -0.5, -0.8])
def test_parameter_recovery(xi):
    # n = 2000 draws from scipy; MLE standard errors are ~ 0.02-0.03 for xi here,
    # so a tolerance of 0.1 is > 3 standard errors.
    x = stats.genextreme.rvs(-xi, loc=1.0, scale=2.0, size=2000, random_state=42)
    est = GEVTailEstimator(n_gof_bootstrap=49, random_state=0).fit(x)
    assert abs(est.shape_ - xi) < 0.1
    assert abs(est.loc_ - 1.0) < 0.15
    assert abs(est.scale_ / 2.0 - 1.0) < 0.1
    assert est.converged_
    assert est.upper_bound_ >= est.endpoint_ >= x.max()
    # likelihood no worse than scipy's own fit (scipy as a reference only)
    c, loc, scale = stats.genextreme.fit(x)
    ll_scipy = stats.genextreme.logpdf(x, c, loc, scale).sum()
    if -c >= -1:
        assert est.loglik_ >= ll_scipy - 1e-6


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


@pytest.mark.parametrize("x, expected", [
    (np.full(50, -1.0), -1.0),                      # constant quantity: bound = the value
    (np.r_[np.zeros(25), np.ones(25)], 1.0),        # two atoms: the top one is tied
    (np.r_[np.arange(48.0), 47.0, 47.0], None),     # tied top, continuous below
])
def test_atoms_with_structural_exponent_use_the_order_statistic_bound(x, expected):
    est = GEVTailEstimator(n_gof_bootstrap=19, random_state=0).fit(x, dimension=2)
    assert est.bound_method_ == "order_statistic" and not est.relies_on_gev_
    assert est.atoms_ and est.infinite_reason_ is None
    assert not est.gof_passed_
    r = order_statistic_bound(x, est.confidence, tail_exponent=1.5, allow_atoms=True)
    assert est.upper_bound_ == r.value >= x.max()
    if expected is not None:
        assert est.upper_bound_ == expected
    # too few maxima stay infinite even with a structural exponent
    short = GEVTailEstimator(n_gof_bootstrap=19).fit(np.full(5, -1.0), dimension=2)
    assert math.isinf(short.upper_bound_) and "too few" in short.infinite_reason_


@pytest.mark.parametrize("method", ["combined", "profile", "order_statistic", "bootstrap"])
def test_bound_never_below_sample_max(method):
    x = gev_rvs(-0.6, 0.0, 1.0, size=100, random_state=5)
    est = GEVTailEstimator(method=method, n_gof_bootstrap=19, random_state=0).fit(x)
    assert est.upper_bound_ >= x.max()
    assert est.bound_method_ == ("order_statistic" if method == "order_statistic" else
                                 est.bound_method_)


def test_order_statistic_bound_formula():
    x = np.linspace(0.0, 1.0, 50)
    b = order_statistic_bound(x, confidence=0.99, k=5, tail_exponent=1.0)
    delta = 0.01
    r = 1.0 / ((1 - delta ** 0.25) ** -1.0 - 1.0)
    assert math.isclose(b.value, 1.0 + r * (1.0 - x[-5]), rel_tol=1e-12)
    # r grows with the tail exponent: a larger exponent is more conservative
    b2 = order_statistic_bound(x, confidence=0.99, k=5, tail_exponent=3.0)
    assert b2.value > b.value


def test_structural_exponent_sets_aside_infinite_profile():
    # xi = -0.05 is indistinguishable from Gumbel at n = 100: the profile bound is
    # infinite, the structural exponent (dimension) still gives a finite bound.
    x = gev_rvs(-0.05, 0.0, 1.0, size=100, random_state=6)
    est = GEVTailEstimator(n_gof_bootstrap=49, random_state=0).fit(x, dimension=40)
    assert est.tail_exponent_ == 20.5
    assert math.isfinite(est.upper_bound_)
    assert est.bound_method_ == "order_statistic" and not est.relies_on_gev_
    assert est.upper_bound_ > 0.0 - 1.0 / -0.05 or est.upper_bound_ >= x.max()


def test_random_state_reproducible_and_clone():
    x = gev_rvs(-0.5, 0.0, 1.0, size=80, random_state=7)
    a = GEVTailEstimator(random_state=0, n_gof_bootstrap=49).fit(x)
    b = clone(a).fit(x)
    assert a.gof_pvalue_ == b.gof_pvalue_ and a.upper_bound_ == b.upper_bound_


def test_gev_fit_explicit_xi_minus_one_solution():
    # At xi = -1 the MLE is explicit: endpoint = max x, scale = mean(max x - x).
    x = gev_rvs(-1.4, 0.0, 1.0, size=300, random_state=8)
    fit = gev_fit(x)
    assert fit.shape >= -1.0 - 1e-12
    if fit.at_boundary == "xi=-1":
        assert math.isclose(fit.endpoint, x.max(), rel_tol=1e-9)
        assert math.isclose(fit.scale, np.mean(x.max() - x), rel_tol=1e-6)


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


def test_endpoint_is_mu_minus_sigma_over_xi_and_equivariant():
    # an algebraic identity (rounding only), and the fit sees the same standardised
    # sample after an affine map of the data
    x = gev_rvs(-0.4, 0.0, 1.0, size=200, random_state=0)
    f = gev_fit(x)
    assert f.shape < 0
    np.testing.assert_allclose(f.endpoint, f.loc - f.scale / f.shape, rtol=1e-10)
    g = gev_fit(3.0 * x + 5.0)
    np.testing.assert_allclose(g.endpoint, 3.0 * f.endpoint + 5.0, rtol=1e-8)


def test_a_gumbel_sample_has_no_finite_profile_bound_and_says_why():
    from roacert.tail import profile_endpoint_bound

    b = profile_endpoint_bound(stats.gumbel_r.rvs(size=200, random_state=3), 0.99)
    assert b.value == math.inf and "Gumbel" in b.reason

