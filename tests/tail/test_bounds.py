"""Endpoint bounds: order-statistic formula, atoms, the profile bound of a Gumbel sample."""

import math

import numpy as np
import pytest
from scipy import stats

from roacert import GEVTailEstimator
from roacert.tail import order_statistic_bound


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


def test_order_statistic_bound_formula():
    x = np.linspace(0.0, 1.0, 50)
    b = order_statistic_bound(x, confidence=0.99, k=5, tail_exponent=1.0)
    delta = 0.01
    r = 1.0 / ((1 - delta ** 0.25) ** -1.0 - 1.0)
    assert math.isclose(b.value, 1.0 + r * (1.0 - x[-5]), rel_tol=1e-12)
    # r grows with the tail exponent: a larger exponent is more conservative
    b2 = order_statistic_bound(x, confidence=0.99, k=5, tail_exponent=3.0)
    assert b2.value > b.value


def test_a_gumbel_sample_has_no_finite_profile_bound_and_says_why():
    from roacert.tail import profile_endpoint_bound

    b = profile_endpoint_bound(stats.gumbel_r.rvs(size=200, random_state=3), 0.99)
    assert b.value == math.inf and "Gumbel" in b.reason
