"""Peaks-over-threshold cross-check: sign convention, MLE vs scipy, bound, degenerate input."""

import math

import numpy as np
import pytest
from scipy import stats

from roacert.tail import GEVTailEstimator, gpd_endpoint_bound, gpd_fit
from roacert.tail._gev import gev_rvs


def _reversed_power(a, n, seed):
    # P(X > -eps) = eps^a on [-1, 0]: excesses are exactly GPD with xi = -1/a.
    return -np.random.default_rng(seed).uniform(size=n) ** (1.0 / a)


@pytest.mark.parametrize("a", [1.5, 3.0, 6.0])
def test_gpd_mle_matches_scipy_reference(a):
    x = _reversed_power(a, 3000, seed=int(10 * a))
    fit = gpd_fit(x, n_exceedances=300)
    top = np.sort(x)[::-1][:301]
    y = top[:-1] - top[-1]
    c, _, scale = stats.genpareto.fit(y, floc=0)  # scipy's c is Coles' xi for the GPD
    ll_scipy = stats.genpareto.logpdf(y, c, 0, scale).sum()
    assert fit.loglik >= ll_scipy - 1e-6
    if -1 <= c <= 0:
        assert abs(fit.shape - c) < 2e-3
    # our log-likelihood is the scipy density at our parameters
    ll_ours = stats.genpareto.logpdf(y, fit.shape, 0, fit.scale).sum()
    assert math.isclose(ll_ours, fit.loglik, rel_tol=1e-8, abs_tol=1e-8)
    assert fit.endpoint >= x.max()


def test_gpd_xi_minus_one_boundary_is_explicit():
    # a = 0.5 (xi = -2) lies beyond the restricted range: the fit is the xi = -1
    # solution, endpoint at the sample maximum and uniform excesses.
    x = _reversed_power(0.5, 4000, seed=1)
    fit = gpd_fit(x, n_exceedances=200)
    assert fit.shape == -1.0 and fit.at_boundary == "xi=-1"
    assert math.isclose(fit.endpoint, x.max(), rel_tol=0, abs_tol=1e-9 * fit.scale)


def test_gpd_bound_covers_and_is_above_max():
    x = _reversed_power(2.0, 5000, seed=2)
    b = gpd_endpoint_bound(x, confidence=0.99)
    assert b.method == "pot" and b.reason is None
    assert x.max() <= b.value and b.value >= 0.0 - 1e-3  # truth 0, a loose check
    b9 = gpd_endpoint_bound(x, confidence=0.9)
    assert b9.value <= b.value


def test_gpd_exponential_tail_gives_infinite_bound():
    x = np.random.default_rng(3).standard_exponential(3000)
    b = gpd_endpoint_bound(x, confidence=0.99)
    assert math.isinf(b.value) and "exponential" in b.reason


@pytest.mark.parametrize("x", [np.full(100, 2.0), np.r_[np.zeros(50), np.ones(50)],
                               np.arange(5.0), np.r_[np.arange(99.0), np.nan],
                               np.r_[np.arange(99.0), np.inf]])
def test_gpd_degenerate_never_finite(x):
    b = gpd_endpoint_bound(x, confidence=0.99)
    assert math.isinf(b.value) and b.reason


def test_estimator_pot_option_is_a_cross_check_only():
    X = gev_rvs(-0.5, 0.0, 1.0, size=(100, 8), random_state=4)
    a = GEVTailEstimator(n_gof_bootstrap=19, random_state=0).fit(X, dimension=2)
    b = GEVTailEstimator(n_gof_bootstrap=19, pot=True, random_state=0).fit(X, dimension=2)
    assert math.isnan(a.bound_pot_) and math.isnan(a.shape_pot_)
    assert b.upper_bound_ == a.upper_bound_  # never enters the certificate
    assert b.bound_pot_ == gpd_endpoint_bound(X.ravel(), 0.99).value
    assert -1.0 <= b.shape_pot_ <= 0.0
