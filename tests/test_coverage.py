"""Seeded coverage studies with derived tolerances (fast versions of benchmarks/coverage.py).

Derivation of the tolerances. In a cell with R independent repetitions, a bound
with true coverage at least ``c`` misses the truth ``X ~ Binomial(R, p)`` times with
``p <= 1 - c``. The cell fails when ``P(Binomial(R, 1 - c) >= X) < alpha / K``: the
binomial lower tail of the coverage, Bonferroni-corrected over the ``K`` cells of the
test, so that a sound bound fails the whole test with probability at most
``alpha = 1e-3``. The seeds are fixed, so a run is reproducible; the tolerance says
how unlucky a correct implementation would have to be to fail it.
"""

import math

import pytest
from scipy import stats

from roacert import LangevinSampler, ROACertifier
from roacert.ground_truth import separable_cubic_case
from roacert.tail import GEVTailEstimator, order_statistic_bound, profile_endpoint_bound
from roacert.tail._bounds import default_k
from roacert.tail._gev import gev_rvs

ALPHA = 1e-3


def _check_coverage(misses, reps, confidence, n_cells):
    p_value = stats.binom.sf(misses - 1, reps, 1.0 - confidence)  # P(X >= misses)
    assert p_value >= ALPHA / n_cells, (
        f"{misses}/{reps} misses at nominal {confidence}: binomial p = {p_value:.2g} "
        f"< {ALPHA}/{n_cells}")


OS_CELLS = [(xi, n, conf) for xi in (-0.3, -0.7, -1.0, -1.5) for n in (50, 200)
            for conf in (0.9, 0.99)]


@pytest.mark.parametrize("xi, n, confidence", OS_CELLS)
def test_order_statistic_bound_with_true_exponent_covers(xi, n, confidence):
    # GEV(0, 1, xi) has endpoint -1/xi and tail exponent a = -1/xi.
    reps = 400
    X = gev_rvs(xi, 0.0, 1.0, size=(reps, n),
                random_state=int(1000 * -xi) + n + int(1000 * confidence))
    z = -1.0 / xi
    misses = sum(order_statistic_bound(x, confidence, k=default_k(n),
                                       tail_exponent=-1.0 / xi).value < z for x in X)
    _check_coverage(misses, reps, confidence, len(OS_CELLS))


def test_larger_exponent_only_raises_the_bound():
    # The structural exponent (d + 1) / 2 >= the true one: coverage can only grow.
    x = gev_rvs(-0.7, 0.0, 1.0, size=100, random_state=1)
    values = [order_statistic_bound(x, 0.99, tail_exponent=a).value
              for a in (1.0, 1.5, 3.0, 10.0)]
    assert values == sorted(values)


@pytest.mark.parametrize("xi", [-0.7, -1.5])
def test_combined_default_is_the_structural_order_statistic_bound(xi):
    # With a structural exponent the combined bound is the order-statistic bound with
    # that exponent (its coverage is the one measured above); the profile bound is
    # still computed and reported. Without one it is max(order statistic, profile)
    # when the fit passes.
    for seed in range(5):
        x = gev_rvs(xi, 0.0, 1.0, size=80, random_state=seed)
        est = GEVTailEstimator(confidence=0.99, tail_exponent=-1.0 / xi,
                               n_gof_bootstrap=19, random_state=seed).fit(x)
        assert est.upper_bound_ == est.bound_order_statistic_
        assert not est.relies_on_gev_ and not math.isnan(est.bound_profile_)
        plug = GEVTailEstimator(confidence=0.99, n_gof_bootstrap=19,
                                random_state=seed).fit(x)
        if plug.gof_passed_ and math.isfinite(plug.bound_profile_):
            assert plug.upper_bound_ == max(plug.bound_profile_,
                                            plug.bound_order_statistic_)


PROFILE_CELLS = [-1.5]  # at xi = -1 the profile bound alone under-covers (0.92 at 0.99)


@pytest.mark.parametrize("xi", PROFILE_CELLS)
def test_profile_bound_covers_at_or_beyond_xi_minus_one(xi):
    # Beyond xi = -1 the restricted fit sits at xi = -1 and the profile bound is
    # conservative (measured 1.00 at nominal 0.99, benchmarks/coverage.py).
    reps, n, confidence = 60, 50, 0.99
    X = gev_rvs(xi, 0.0, 1.0, size=(reps, n), random_state=20 + int(-10 * xi))
    misses = sum(profile_endpoint_bound(x, confidence).value < -1.0 / xi for x in X)
    _check_coverage(misses, reps, confidence, len(PROFILE_CELLS))


@pytest.mark.slow
@pytest.mark.parametrize("xi", [-0.3, -0.7, -1.0, -1.5])
def test_default_estimator_covers_at_099(xi):
    reps, n, confidence = 100, 100, 0.99
    X = gev_rvs(xi, 0.0, 1.0, size=(reps, n), random_state=40 + int(-10 * xi))
    misses = 0
    for r, x in enumerate(X):
        est = GEVTailEstimator(confidence=confidence, tail_exponent=-1.0 / xi,
                               n_gof_bootstrap=49, random_state=r).fit(x)
        misses += est.upper_bound_ < -1.0 / xi
    _check_coverage(misses, reps, confidence, 4)


def test_end_to_end_separable_cubic_small():
    # Exact answer: sup Vdot/V on {0 < V <= rho} = 2 max_i(b_i rho - a_i), negative
    # below rho*. Each run's bound is >= exact with probability >= 0.99 (if the
    # tail assumptions hold), so misses over 3 runs are checked as above; above rho*
    # a counterexample exists and nothing may be certified (exact, not statistical).
    sampler = LangevinSampler(n_chains=512, n_steps=100, n_polish_steps=300)
    misses = 0
    for seed in range(3):
        case = separable_cubic_case(2, random_state=seed)
        cert = ROACertifier(sampler=sampler, random_state=seed)
        below = cert.certify_level(case.system, case.V, 0.9 * case.rho_star)
        exact = case.exact("sublevel", 0.9 * case.rho_star)
        misses += below.upper_bound < exact
        assert below.evidence["n_chains"] == 512
        above = cert.certify_level(case.system, case.V, 1.1 * case.rho_star)
        assert not above.certified
    _check_coverage(misses, 3, 0.99, 1)
