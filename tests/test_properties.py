"""Property-based tests (hypothesis) over random small systems and candidates."""

import numpy as np
import torch
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from roacert import BisectionSearch, GEVTailEstimator, LangevinSampler, ROACertifier
from roacert._result import STATUSES as STATUSES_ALL
from roacert.lyapunov import QuadraticLyapunov, lie_derivative
from roacert.systems import ODESystem
from roacert.tail._gev import gev_rvs

FAST = dict(n_chains=256, n_steps=150, n_polish_steps=200)
SETTINGS = dict(deadline=None, derandomize=True,
                suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large])


def _random_system(seed):
    """2-D ``dx/dt = A x + c * (x^T x) B x``: Hurwitz A, cubic term that bounds the ROA."""
    rng = np.random.default_rng(seed)
    eig = -rng.uniform(0.3, 2.0, size=2)
    Q, _ = np.linalg.qr(rng.standard_normal((2, 2)))
    A = Q @ np.diag(eig) @ Q.T + np.array([[0.0, 1.0], [0.0, 0.0]]) * rng.uniform(-1, 1)
    B = rng.standard_normal((2, 2))
    c = rng.uniform(0.2, 1.0)
    At, Bt = torch.tensor(A), torch.tensor(B)

    def f(x):
        return x @ At.to(x).T + c * (x ** 2).sum(1, keepdim=True) * (x @ Bt.to(x).T)

    return ODESystem(f, dim=2, name=f"random{seed}"), A


def _vdot_max_inside(system, V, rho, n=40000, seed=0):
    """Largest Vdot over dense random states of {V <= rho} (a check independent of roacert)."""
    P = V.P
    L = np.linalg.cholesky(np.linalg.inv(P))
    rng = np.random.default_rng(seed)
    z = rng.standard_normal((n, 2))
    z *= (np.sqrt(rng.uniform(0, 1, n)) / np.linalg.norm(z, axis=1))[:, None]
    x = torch.as_tensor(np.sqrt(rho) * z @ L.T)
    _, vdot = lie_derivative(system, V, x)
    return float(vdot.max())


@settings(max_examples=2, **SETTINGS)
@given(seed=st.integers(0, 10_000))
def test_certified_set_holds_no_sampled_violation(seed):
    system, A = _random_system(seed)
    V = QuadraticLyapunov.from_linearization(system)
    cert = ROACertifier(sampler=LangevinSampler(**FAST), search=BisectionSearch(rtol=0.05),
                        random_state=seed).fit(system, V)
    assert set(cert.history_.status) <= set(STATUSES_ALL)
    if cert.certified_rho_ > 0:
        assert _vdot_max_inside(system, V, cert.certified_rho_, seed=seed) < 0
    for res in cert.results_:
        if res.status == "rejected":
            x = torch.as_tensor(res.counterexample)[None, :]
            v, vdot = lie_derivative(system, V, x)
            assert float(v[0]) <= res.rho and float(vdot[0]) >= 0


@settings(max_examples=2, **SETTINGS)
@given(seed=st.integers(0, 10_000), scale=st.floats(0.01, 100.0))
def test_scaling_V_scales_the_level(seed, scale):
    system, _ = _random_system(seed)
    V = QuadraticLyapunov.from_linearization(system)
    cV = QuadraticLyapunov(scale * V.P)
    cert = ROACertifier(sampler=LangevinSampler(**FAST), search=BisectionSearch(rtol=0.05),
                        random_state=0).fit(system, V)
    rho = cert.certified_rho_
    for level in (0.5 * rho, 4.0 * rho):
        if level <= 0:
            continue
        a = ROACertifier(sampler=LangevinSampler(**FAST), random_state=1).certify_level(
            system, V, level)
        b = ROACertifier(sampler=LangevinSampler(**FAST), random_state=1).certify_level(
            system, cV, scale * level)
        assert a.status == b.status
        if a.certified:
            # the decay ratio Vdot / V does not change when V is scaled
            assert np.isclose(a.upper_bound, b.upper_bound, rtol=1e-3)


@settings(max_examples=10, **SETTINGS)
@given(xi=st.floats(-0.9, -0.1), n=st.integers(30, 200), seed=st.integers(0, 2**31 - 1),
       method=st.sampled_from(["combined", "profile", "order_statistic"]))
def test_bound_grows_with_confidence(xi, n, seed, method):
    _check_monotone_in_confidence(xi, n, seed, method)


def test_combined_bound_grows_with_confidence():
    # found by hypothesis: the combined bound once set an infinite profile bound
    # aside, so a finite profile bound at 0.8 exceeded the bound at 0.9
    _check_monotone_in_confidence(-0.25, 30, 0, "combined")


def _check_monotone_in_confidence(xi, n, seed, method):
    x = gev_rvs(xi, 0.0, 1.0, size=n, random_state=seed)
    bounds = []
    for conf in (0.8, 0.9, 0.99, 0.999):
        est = GEVTailEstimator(confidence=conf, method=method, n_gof_bootstrap=49,
                               random_state=0).fit(x, dimension=3)
        bounds.append(est.upper_bound_)
    assert all(b >= x.max() for b in bounds)
    assert all(lo <= hi for lo, hi in zip(bounds, bounds[1:], strict=False)), bounds


@settings(max_examples=8, **SETTINGS)
@given(seed=st.integers(0, 10_000), rho=st.floats(0.05, 20.0))
def test_status_is_always_one_of_three(seed, rho):
    system, _ = _random_system(seed)
    V = QuadraticLyapunov.from_linearization(system)
    res = ROACertifier(sampler=LangevinSampler(n_chains=128, n_steps=60, n_polish_steps=60),
                       random_state=seed).certify_level(system, V, rho)
    assert res.status in STATUSES_ALL
    assert (res.counterexample is not None) == (res.status == "rejected")
    if res.certified:
        assert res.upper_bound < 0 and res.max_observed <= res.upper_bound
