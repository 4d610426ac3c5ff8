"""GEV distribution and fit: sign convention, parameter recovery, the endpoint."""

import math

import numpy as np
import pytest
from scipy import stats

from roacert import GEVTailEstimator
from roacert.tail import gev_cdf, gev_fit, gev_logpdf, gev_rvs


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


def test_gev_fit_explicit_xi_minus_one_solution():
    # At xi = -1 the MLE is explicit: endpoint = max x, scale = mean(max x - x).
    x = gev_rvs(-1.4, 0.0, 1.0, size=300, random_state=8)
    fit = gev_fit(x)
    assert fit.shape >= -1.0 - 1e-12
    if fit.at_boundary == "xi=-1":
        assert math.isclose(fit.endpoint, x.max(), rel_tol=1e-9)
        assert math.isclose(fit.scale, np.mean(x.max() - x), rel_tol=1e-6)


def test_endpoint_is_mu_minus_sigma_over_xi_and_equivariant():
    # an algebraic identity (rounding only), and the fit sees the same standardised
    # sample after an affine map of the data
    x = gev_rvs(-0.4, 0.0, 1.0, size=200, random_state=0)
    f = gev_fit(x)
    assert f.shape < 0
    np.testing.assert_allclose(f.endpoint, f.loc - f.scale / f.shape, rtol=1e-10)
    g = gev_fit(3.0 * x + 5.0)
    np.testing.assert_allclose(g.endpoint, 3.0 * f.endpoint + 5.0, rtol=1e-8)
