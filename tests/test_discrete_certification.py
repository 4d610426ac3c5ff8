"""Discrete-time maps and the margin kappa: the pipeline against exact answers."""

import numpy as np
import pytest
import scipy.linalg
import torch
from fast_settings import FAST_SAMPLER
from sklearn.utils._param_validation import InvalidParameterError

from roacert import BisectionSearch, LangevinSampler, ROACertifier
from roacert.exceptions import NotLocallyStableError
from roacert.ground_truth import discrete_linear_quadratic_case, scaled_normal_map_case
from roacert.lyapunov import QuadraticLyapunov
from roacert.systems import DiscreteSystem, InvertedPendulum, LinearSystem, discretize


def _fast(**kw):
    return ROACertifier(sampler=LangevinSampler(**FAST_SAMPLER), **kw)


def _exact_map_sup(case):
    # recomputed here from the pencil, not trusting ground_truth
    A, P = case.system.linear_part(), case.V.P
    return scipy.linalg.eigh(A.T @ P @ A - P, P, eigvals_only=True)[-1]


@pytest.mark.parametrize("n", [2, pytest.param(10, marks=pytest.mark.slow),
                               pytest.param(50, marks=pytest.mark.slow)])
def test_linear_map_bound_is_valid_and_tight(n):
    case = discrete_linear_quadratic_case(n, random_state=n)
    exact = _exact_map_sup(case)
    assert np.isclose(case.ratio_max, exact)
    cert = ROACertifier(random_state=0) if n > 2 else _fast(random_state=0)
    res = cert.certify_level(case.system, case.V, 1.7)
    assert res.status == "certified", res.reason
    chains = res.tail["upper_bound_chains"]
    assert chains >= exact  # coverage of the chains' own bound
    assert res.upper_bound <= exact + 0.02 * abs(exact)
    assert res.max_observed <= exact + 1e-9 * abs(exact)


@pytest.mark.parametrize("side, certified", [(-0.02, True), (0.02, False)])
def test_linear_map_kappa_at_the_decay_rate(side, certified):
    case = discrete_linear_quadratic_case(2, random_state=2)
    rate = -case.ratio_max
    cert = _fast(kappa=rate * (1 + side), confirm=False, random_state=0,
                 search=BisectionSearch(rho_high=4.0, rtol=0.5)).fit(case.system, case.V)
    if certified:
        assert cert.certified_rho_ >= 4.0
    else:
        # ratio + kappa tends to a positive limit at the origin: every level fails
        assert cert.certified_rho_ == 0.0
        assert (cert.history_.status == "rejected").all()
        assert "tends to" in cert.results_[0].reason


@pytest.mark.parametrize("kappa", [0.0, 0.1])
def test_nonlinear_map_largest_level(kappa):
    case = scaled_normal_map_case(3, random_state=0)
    rho_star = case.rho_star(kappa)
    cert = _fast(kappa=kappa, random_state=0, search=BisectionSearch(rtol=0.05))
    below = cert.certify_level(case.system, case.V, 0.9 * rho_star)
    assert below.status == "certified", below.reason
    exact = case.sup_ratio(0.9 * rho_star) + kappa
    assert below.tail["upper_bound_chains"] >= exact
    assert below.upper_bound <= exact + 0.05 * abs(exact)
    above = cert.certify_level(case.system, case.V, 1.1 * rho_star)
    assert above.status == "rejected"
    # the counterexample, re-checked here: 0 < V(x) <= rho, V(F(x)) - V(x) >= -kappa V(x)
    x = torch.as_tensor(above.counterexample)[None, :]
    v, v_next = float(case.V(x)[0]), float(case.V(case.system(x))[0])
    assert 0 < v <= 1.1 * rho_star and v_next - v >= -kappa * v
    assert "V(F(x))" in above.reason


@pytest.mark.slow
@pytest.mark.parametrize("n", [10, 50])
def test_nonlinear_map_fit_recovers_the_level(n):
    case = scaled_normal_map_case(n, random_state=n)
    cert = ROACertifier(random_state=0, search=BisectionSearch(rtol=0.02)).fit(
        case.system, case.V)
    assert 0.9 * case.rho_star() <= cert.certified_rho_ <= case.rho_star()


def test_kappa_shifts_the_continuous_ratio_exactly():
    from roacert.ground_truth import linear_quadratic_case

    case = linear_quadratic_case(3, random_state=1)
    res = _fast(random_state=0, kappa=0.1).certify_level(case.system, case.V, 1.0)
    assert np.isclose(res.tail["core_rate"], case.ratio_max + 0.1)
    # the margin above the decay rate: a counterexample at the origin
    res = _fast(random_state=0, kappa=-case.ratio_max * 1.01).certify_level(
        case.system, case.V, 1.0)
    assert res.status == "rejected" and "Vdot / V + kappa" in res.reason


def test_kappa_is_validated_in_fit():
    case = discrete_linear_quadratic_case(2, random_state=0)
    with pytest.raises(InvalidParameterError, match="kappa"):
        ROACertifier(kappa=-0.1).fit(case.system, case.V)


def test_map_needs_a_schur_linearization():
    F = DiscreteSystem(LinearSystem(np.diag([1.05, 0.5])), dim=2)
    with pytest.raises(NotLocallyStableError, match="Schur"):
        _fast().fit(F, QuadraticLyapunov(np.eye(2)))


def test_map_refuses_the_boundary_formulation():
    case = discrete_linear_quadratic_case(2, random_state=0)
    with pytest.raises(ValueError, match="discrete-time map"):
        ROACertifier(region="boundary").certify_level(case.system, case.V, 1.0)


def test_record_round_trip_keeps_kappa():
    case = scaled_normal_map_case(2, random_state=0)
    cert = _fast(kappa=0.05, random_state=0,
                 search=BisectionSearch(rho_low=0.1, rho_high=0.2, rtol=0.5),
                 confirm=False).fit(case.system, case.V)
    again = ROACertifier.from_record(cert.to_json())
    assert again.kappa == 0.05
    assert again.get_params()["sampler"].get_params() == cert.sampler.get_params()


# the saturated loop's RK4 step costs a vector-Jacobian product through four stages:
# about 30 s on two cores
@pytest.mark.slow
def test_discretized_pendulum_certified_level_converges():
    F = discretize(InvertedPendulum().closed_loop(), dt=0.05, method="rk4")
    V = QuadraticLyapunov.from_linearization(F)
    cert = _fast(random_state=0, confirm=False,
                 search=BisectionSearch(rho_low=20.0, rho_high=400.0, rtol=0.3)).fit(F, V)
    assert cert.certified_rho_ >= 20.0
    # states of the certified set converge under the map (simulation)
    rng = np.random.RandomState(0)
    radius = np.sqrt(cert.certified_rho_ / np.linalg.eigvalsh(V.P)[0])
    X = rng.uniform(-radius, radius, size=(20000, 2))
    X = X[cert.predict(X)][:400]
    assert len(X) == 400
    x = torch.as_tensor(X)
    with torch.no_grad():
        for _ in range(600):
            x = F(x)
    assert float(x.abs().max()) < 1e-6
