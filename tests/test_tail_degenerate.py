"""Degenerate block maxima: a clear status and reason, never a finite bound by accident.

Checked at three levels: the bound functions, :class:`GEVTailEstimator`, and the
certifier's level status (reached with a stand-in sampler whose chain values are
chosen by the test, so ``_certifier.py`` is exercised unchanged).
"""

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from sklearn.base import BaseEstimator

from roacert import ROACertifier
from roacert.ground_truth import linear_quadratic_case
from roacert.sampling import SampleResult
from roacert.tail import (
    GEVTailEstimator,
    gpd_endpoint_bound,
    order_statistic_bound,
    percentile_bootstrap_bound,
    profile_endpoint_bound,
)

DEGENERATE = {
    "all equal": (np.full(60, -1.0), "equal"),
    "two values": (np.r_[np.full(30, -2.0), np.full(30, -1.0)], "distinct"),
    "n < 10": (-np.arange(1.0, 6.0), "too few"),
    "NaN": (np.r_[-np.arange(1.0, 50.0), np.nan], "NaN"),
    "inf": (np.r_[-np.arange(1.0, 50.0), np.inf], "infinite"),
    "-inf": (np.r_[-np.arange(1.0, 50.0), -np.inf], "infinite"),
    "tied top": (np.r_[-np.arange(1.0, 50.0), -1.0], "tied"),
}

ATOMS = ("all equal", "two values", "tied top")

BOUNDS = [
    lambda x: profile_endpoint_bound(x, 0.99),
    lambda x: order_statistic_bound(x, 0.99, tail_exponent=1.5),
    lambda x: order_statistic_bound(x, 0.99),
    lambda x: percentile_bootstrap_bound(x, 0.99, 50, random_state=0),
    lambda x: gpd_endpoint_bound(x, 0.99),
]


@pytest.mark.parametrize("case", list(DEGENERATE))
@pytest.mark.parametrize("bound", range(len(BOUNDS)))
def test_bound_functions_give_inf_with_reason(case, bound):
    x, _ = DEGENERATE[case]
    b = BOUNDS[bound](x)
    assert math.isinf(b.value) and b.value > 0
    assert isinstance(b.reason, str) and b.reason


@pytest.mark.parametrize("case", list(DEGENERATE))
@pytest.mark.parametrize("method", ["combined", "profile", "order_statistic", "bootstrap"])
def test_estimator_infinite_with_reason_or_clear_error(case, method):
    x, word = DEGENERATE[case]
    est = GEVTailEstimator(method=method, n_gof_bootstrap=19, n_bootstrap=50,
                           random_state=0)
    if not np.isfinite(x).all():
        # scikit-learn's input contract: non-finite input is refused with an error
        # that names it, never silently fitted.
        with pytest.raises(ValueError, match="NaN|infinity"):
            est.fit(x, dimension=2)
        return
    est.fit(x, dimension=2)
    assert not est.gof_passed_
    if case in ATOMS and method in ("combined", "order_statistic"):
        # atoms are a tail exponent 0 < (d + 1) / 2: the structural order-statistic
        # bound stays conservative, never below the sample maximum
        assert word in est.atoms_ and est.bound_method_ == "order_statistic"
        assert math.isfinite(est.upper_bound_) and est.upper_bound_ >= x.max()
        assert not est.relies_on_gev_
        return
    assert est.upper_bound_ == math.inf
    assert word in est.infinite_reason_
    assert est.bound_method_ is None


@settings(max_examples=40, deadline=None)
@given(st.lists(st.integers(-5, 5), min_size=1, max_size=80),
       st.floats(0.5, 0.9999))
def test_few_distinct_values_never_give_a_finite_bound(values, confidence):
    # At most 11 distinct values, and atoms: a GEV never applies.
    x = np.asarray(values, dtype=float) * 0.1
    if np.unique(x).size >= 10 and np.count_nonzero(x == x.max()) == 1:
        return  # 10 or 11 distinct values with a unique maximum: not degenerate
    est = GEVTailEstimator(confidence=confidence, n_gof_bootstrap=9,
                           random_state=0).fit(x)
    assert math.isinf(est.upper_bound_)
    # with a structural exponent the atoms get the order-statistic bound, which is
    # never below the sample maximum (and infinite for fewer than 10 maxima)
    est = GEVTailEstimator(confidence=confidence, n_gof_bootstrap=9,
                           random_state=0).fit(x, dimension=3)
    assert est.upper_bound_ >= x.max()
    assert math.isfinite(est.upper_bound_) == (x.size >= 10)


# ---------------------------------------------------------------- certifier status
class FixedValuesSampler(BaseEstimator):
    """Stand-in sampler that reports the given per-chain values."""

    def __init__(self, values=None, random_state=None):
        self.values = values
        self.random_state = random_state

    def sample(self, region):
        v = np.asarray(self.values, dtype=float)
        finite = v[np.isfinite(v)]
        return SampleResult(
            values=v, local_maxima=v.copy(), states=np.zeros((v.size, region.dim)),
            max_observed=float(finite.max()) if finite.size else -np.inf,
            argmax_state=np.zeros(region.dim), counterexample=None, n_steps_run=0,
            n_evaluations=v.size, diagnostics={"q_scale": 1.0, "n_non_star_rays": 0})


@pytest.fixture(scope="module")
def linear2():
    return linear_quadratic_case(2, random_state=0)


@pytest.mark.parametrize("values, expected", [
    (np.full(400, -1.0), -1.0),  # a constant monitored quantity
    (np.r_[np.full(200, -2.0), np.full(200, -1.0)], -1.0),  # block maxima -2 and -1
])
def test_certifier_certifies_a_flat_top_at_its_value(linear2, values, expected):
    cert = ROACertifier(sampler=FixedValuesSampler(values=values), random_state=0,
                        tail_estimator=GEVTailEstimator(n_gof_bootstrap=19))
    res = cert.certify_level(linear2.system, linear2.V, 1.0)
    assert res.status == "certified" and res.upper_bound == expected
    assert res.tail["atoms"] and "tied maxima" in res.reason


@pytest.mark.parametrize("values, word", [
    (-np.linspace(1.0, 1.1, 56), "too few"),  # 7 blocks
    (np.full(56, -1.0), "too few"),  # 7 blocks, flat
])
def test_certifier_status_inconclusive_on_degenerate_values(linear2, values, word):
    cert = ROACertifier(sampler=FixedValuesSampler(values=values), random_state=0,
                        tail_estimator=GEVTailEstimator(n_gof_bootstrap=19))
    res = cert.certify_level(linear2.system, linear2.V, 1.0)
    assert res.status == "inconclusive" and not res.certified
    assert math.isinf(res.upper_bound)
    assert word in res.reason or word in (res.tail.get("infinite_reason") or "")


@pytest.mark.parametrize("bad, count", [(np.nan, 1), (np.inf, 1), (-np.inf, 8)])
def test_certifier_refuses_non_finite_chain_values(linear2, bad, count):
    # NaN anywhere, +inf anywhere, or a whole block of -inf (a single -inf chain value
    # is harmless: its block maximum is another chain's finite value).
    values = np.r_[np.full(count, bad), -np.linspace(1.0, 2.0, 400 - count)]
    cert = ROACertifier(sampler=FixedValuesSampler(values=values), random_state=0,
                        tail_estimator=GEVTailEstimator(n_gof_bootstrap=19))
    with pytest.raises(ValueError, match="NaN|infinity"):
        cert.certify_level(linear2.system, linear2.V, 1.0)
