"""The whole pipeline against problems whose answer is known exactly."""

import numpy as np
import pytest
import scipy.linalg

from roacert import LangevinSampler, ROACertifier
from roacert.ground_truth import linear_quadratic_case, separable_cubic_case
from roacert.lyapunov import PolynomialLyapunov, QuadraticLyapunov

RHO_QUAD = 2.304478  # exact largest level of the linearization quadratic (reference data)


@pytest.mark.parametrize("n", [2, 10, 50])
@pytest.mark.parametrize("region", ["sublevel", "boundary"])
def test_linear_bound_is_valid_and_tight(n, region):
    case = linear_quadratic_case(n, random_state=n)
    M, P = case.system.M, case.V.P
    # the exact value, recomputed here from the pencil (not trusting ground_truth)
    lam = scipy.linalg.eigh(M.T @ P + P @ M, P, eigvals_only=True)[-1]
    rho = 1.7
    exact = lam if region == "sublevel" else rho * lam
    assert np.isclose(case.exact(region, rho), exact)
    cert = ROACertifier(region=region, random_state=0)
    res = cert.certify_level(case.system, case.V, rho)
    assert res.status == "certified", res.reason
    # the chains' bound: on the sublevel set the reported one is never below the
    # limit at the origin, which is this exact value, so it would pass by construction
    chains = res.tail["upper_bound_chains"]
    assert chains >= exact
    assert res.upper_bound >= chains
    assert res.upper_bound <= exact + 0.05 * abs(exact)
    assert res.max_observed <= exact + 1e-9 * abs(exact)
    assert res.counterexample is None


# the same fit as the default-run frozen case vdp_quadratic (every level's status
# and bound) and the README's example (its certified level)
@pytest.mark.slow
def test_vdp_linearization_quadratic(vdp):
    V = QuadraticLyapunov.from_linearization(vdp)
    np.testing.assert_allclose(V.P, [[1.5, -0.5], [-0.5, 1.0]], atol=1e-12)
    cert = ROACertifier(confidence=0.99, random_state=0).fit(vdp, V)
    assert 0.97 * RHO_QUAD <= cert.certified_rho_ <= RHO_QUAD
    assert cert.certificate_.status == "certified"
    # levels above the exact one are rejected by counterexamples, never certified
    above = cert.history_[cert.history_.rho > RHO_QUAD]
    assert len(above) and (above.status == "rejected").all()


# a full fit on the autograd path: 45 s on two cores (the frozen-certificate test's
# slow case covers the same candidate)
@pytest.mark.slow
def test_vdp_sos_degree6(vdp, vdp_reference):
    cand = next(c for c in vdp_reference["candidates"] if c["name"] == "sos_deg6")
    V = PolynomialLyapunov.from_terms(cand["V_terms"], dim=2)
    cert = ROACertifier(sampler=LangevinSampler(n_chains=512), random_state=0,
                        ).fit(vdp, V)
    assert 0.97 <= cert.certified_rho_ <= cand["grid_exact_rho"]


def test_rejected_level_returns_a_true_counterexample(vdp):
    import torch

    from roacert.lyapunov import lie_derivative

    V = QuadraticLyapunov.from_linearization(vdp)
    res = ROACertifier(random_state=1).certify_level(vdp, V, 3.0)
    assert res.status == "rejected"
    x = torch.as_tensor(res.counterexample, dtype=torch.float64)[None, :]
    v, vdot = lie_derivative(vdp, V, x)
    assert 0 < float(v[0]) <= 3.0
    assert float(vdot[0]) >= 0.0


def test_separable_cubic_exact_values():
    import torch

    from roacert.ground_truth import separable_cubic_case
    from roacert.lyapunov import lie_derivative

    case = separable_cubic_case(6, random_state=3)
    a, b, U = case.system.a, case.system.b, case.system.U
    rho = 0.8 * case.rho_star
    # the maximising vertex y = sqrt(rho) e_i attains the stated boundary maximum
    i = int(np.argmax(b * rho ** 2 - a * rho))
    x = torch.as_tensor(np.sqrt(rho) * U[:, i])[None, :]
    v, vdot = lie_derivative(case.system, case.V, x)
    assert np.isclose(float(vdot[0]), case.exact("boundary", rho), rtol=1e-12)
    # no random state on the sphere exceeds it
    rng = np.random.default_rng(0)
    z = rng.standard_normal((20000, 6))
    z *= np.sqrt(rho) / np.linalg.norm(z, axis=1, keepdims=True)
    _, vd = lie_derivative(case.system, case.V, torch.as_tensor(z))
    assert float(vd.max()) <= case.exact("boundary", rho) + 1e-12


@pytest.mark.parametrize("region", ["sublevel", "boundary"])
def test_separable_cubic_bound_is_valid_and_tight(region):
    from roacert.ground_truth import separable_cubic_case

    case = separable_cubic_case(10, random_state=1)
    rho = 0.9 * case.rho_star
    exact = case.exact(region, rho)
    res = ROACertifier(region=region, random_state=0).certify_level(case.system, case.V, rho)
    assert res.status == "certified", res.reason
    assert exact <= res.upper_bound <= exact + 0.05 * abs(exact)
    # above the exact level the sampler finds a counterexample
    res = ROACertifier(region=region, random_state=0).certify_level(
        case.system, case.V, 1.1 * case.rho_star)
    assert res.status == "rejected"


@pytest.mark.parametrize("region", ["sublevel", "boundary"])
def test_isotropic_system_with_constant_decay_ratio_certifies(region):
    # f = -x, V = |x|^2: Vdot / V = -2 everywhere and Vdot = -2 rho on {V = rho}; the
    # chain values are exactly tied (an atom), which the structural order-statistic
    # bound handles: the bound is the value itself.
    from roacert.systems import LinearSystem

    system = LinearSystem(-np.eye(4))
    V = QuadraticLyapunov(np.eye(4))
    res = ROACertifier(region=region, random_state=0).certify_level(system, V, 1.0)
    assert res.status == "certified", res.reason
    assert np.isclose(res.upper_bound, -2.0, rtol=1e-12)


def test_exact_values_refuse_an_unknown_region():
    with pytest.raises(ValueError, match="region"):
        linear_quadratic_case(3, random_state=0).exact("Sublevel")
    with pytest.raises(ValueError, match="region"):
        separable_cubic_case(3, random_state=0).exact("nonsense", rho=2.0)


@pytest.mark.parametrize("factory", ["sharp_peak_case", "peak_widths_case",
                                     "misleading_rays_case"])
def test_separable_power_exact_level(factory):
    """The vertex value bounds every state's and is attained on the peak's axis from
    the exact level up (below it another vertex can be higher)."""
    import torch

    from roacert import ground_truth

    case = getattr(ground_truth, factory)(8, random_state=3)
    for rho in (0.9 * case.rho_star, case.rho_star, 1.05 * case.rho_star):
        x = torch.as_tensor(np.sqrt(rho) * case.peak)[None]
        at_peak = float(2 * (x * case.system(x)).sum() / rho)
        assert at_peak <= case.exact("sublevel", rho) + 1e-12
        if rho >= case.rho_star:
            assert at_peak == pytest.approx(case.exact("sublevel", rho), abs=1e-12)
        X = torch.as_tensor(np.random.RandomState(0).standard_normal((4000, 8)))
        r = rho * np.random.RandomState(1).uniform(0.01, 1.0, size=(4000, 1))
        X = X / X.norm(dim=1, keepdim=True) * torch.as_tensor(np.sqrt(r))
        ratio = 2 * (X * case.system(X)).sum(1) / (X ** 2).sum(1)
        assert float(ratio.max()) <= case.exact("sublevel", rho) + 1e-12
        assert case.exact("boundary", rho) == pytest.approx(rho * case.exact("sublevel", rho))
    assert case.exact("sublevel", case.rho_star) == pytest.approx(0.0, abs=1e-12)
    assert case.on_peak(case.peak[None])[0]


def test_two_machine_area_agrees_with_simulation_on_a_grid(one_torch_thread):
    from roacert.ground_truth import simulated_roa_area_2d, two_machine_roa_area
    from roacert.systems import TwoMachinePower

    area, error = two_machine_roa_area(max_step=0.01)
    assert error < 1e-3
    grid, grid_error, _ = simulated_roa_area_2d(TwoMachinePower(), (-2.0, -3.0), (3.0, 1.5),
                                                n_grid=80, t_end=40.0, dt=0.05)
    assert abs(grid - area) <= grid_error
    # a box inside the region: its whole area
    inner, _ = two_machine_roa_area((-0.2, -0.2), (0.2, 0.2), max_step=0.05)
    assert np.isclose(inner, 0.16, rtol=1e-12)
