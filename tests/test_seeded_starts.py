"""Seeded starts from the linearisation and sequential looks within a level."""

import numpy as np
import pytest
import scipy.linalg
import torch
from sklearn.base import clone

from roacert import BlockMaxima, LangevinSampler, ROACertifier
from roacert._level_test import decide, look_sizes
from roacert._region import Region, linearization_directions, preconditioner
from roacert.ground_truth import linear_quadratic_case, separable_cubic_case
from roacert.sampling._starts import warm_points


def _region(case, rho=1.0, kind="sublevel"):
    T = preconditioner(case.V, case.system.dim)
    return Region(case.system, case.V, rho, kind=kind, transform=T)


def test_linearization_directions_are_the_pencil_eigenvectors():
    case = linear_quadratic_case(12, random_state=3)
    M, P = case.system.M, case.V.P
    T = preconditioner(case.V, 12)
    D = linearization_directions(M, 2 * P, T)
    np.testing.assert_allclose(np.linalg.norm(D, axis=1), 1.0, atol=1e-12)
    # the decay ratio along the first direction is the exact supremum, and the
    # ratios along all rows are the generalized eigenvalues in decreasing order
    X = D @ T.T
    ratios = np.einsum("ij,jk,ik->i", X, M.T @ P + P @ M, X) / np.einsum(
        "ij,jk,ik->i", X, P, X)
    lam = scipy.linalg.eigh(M.T @ P + P @ M, P, eigvals_only=True)[::-1]
    np.testing.assert_allclose(ratios, lam, rtol=1e-9, atol=1e-12)
    assert np.isclose(ratios[0], case.ratio_max)


def test_seed_rays_rank_by_the_value_at_the_level():
    case = separable_cubic_case(30, random_state=0)
    region = _region(case, rho=0.99 * case.rho_star)
    rays = LangevinSampler(n_seed_directions=5).seed_rays(region)
    assert rays.shape == (5, 30)
    # the best ray is the axis U e_i of the smallest level a_i / b_i
    i = int(np.argmin(case.system.a / case.system.b))
    axis = case.system.U[:, i]
    assert abs(float(rays[0].numpy() @ axis)) > 1 - 1e-9
    assert LangevinSampler(linearization_starts=0.0).seed_rays(region) is None


def test_seeded_share_is_the_parameter():
    case = separable_cubic_case(40, random_state=1)
    region = _region(case)
    sampler = LangevinSampler(linearization_starts=0.25, n_seed_directions=8, seed_spread=0.1)
    rays = sampler.seed_rays(region)
    gen = torch.Generator().manual_seed(0)
    n = 4000
    y = sampler._start_law(region, rays).draw(region, n, gen)
    u = y / torch.linalg.vector_norm(y, dim=1, keepdim=True)
    cos = (u @ rays.T).max(dim=1).values
    # seeded starts lie within 0.1 rad of a ray (cos >= 0.995); a uniform direction
    # in 40-D has |cos| >= 0.9 with probability < 1e-15 for each of 8 rays
    seeded = int((cos >= np.cos(0.1) - 1e-12).sum())
    assert int(((cos > 0.9) & (cos < np.cos(0.1) - 1e-12)).sum()) == 0
    # binomial(4000, 0.25): sd 27.4, and 5 sd leave a failure chance below 1e-6
    assert abs(seeded - 1000) <= 5 * np.sqrt(n * 0.25 * 0.75)


@pytest.mark.parametrize("n, seed", [(100, 0)])
def test_seeded_starts_find_the_thin_global_basin(n, seed):
    # the instance of benchmarks/scalability.py where 1024 uniform chains missed the
    # highest vertex and the certifier issued false certificates 5 times in 5
    case = separable_cubic_case(n, random_state=seed)
    rho = 0.99 * case.rho_star
    region = _region(case, rho=rho)
    exact = 2 * np.max(case.system.b * rho - case.system.a)  # sup of Vdot / V
    res = LangevinSampler(n_chains=512, random_state=0).sample(region)
    assert res.local_maxima.max() >= exact - 1e-6 * abs(exact)
    assert res.max_observed <= exact + 1e-9 * abs(exact)


def test_cubic_scalability_instance_is_not_falsely_certified():
    case = separable_cubic_case(100, random_state=0)
    cert = ROACertifier(confidence=0.99, random_state=0).fit(case.system, case.V)
    assert 0.95 * case.rho_star <= cert.certified_rho_ <= case.rho_star


def test_look_sizes():
    assert look_sizes(2, LangevinSampler(n_chains=1024), 10) == [256, 1024]
    blocks = BlockMaxima(block_size=4)
    assert look_sizes(3, LangevinSampler(n_chains=1024), 10, blocks) == [64, 256, 1024]
    # with blocks of 8 (the default) a look needs 80 chains: the 64-chain one is dropped
    assert look_sizes(3, LangevinSampler(n_chains=1024), 10, BlockMaxima()) == [256, 1024]
    assert look_sizes(1, LangevinSampler(), 500) is None
    assert look_sizes("auto", LangevinSampler(), 10) is None  # auto, small
    assert look_sizes("auto", LangevinSampler(n_chains=400), 50) == [100, 400]
    assert look_sizes("auto", LangevinSampler(n_chains=100), 50, blocks) is None
    assert look_sizes(4, LangevinSampler(n_chains=2), 5) is None


def test_first_look_certifies_far_from_the_boundary():
    case = linear_quadratic_case(60, random_state=0)
    cert = ROACertifier(confidence=0.99, random_state=0)
    res = cert.certify_level(case.system, case.V, 1.0)
    assert res.status == "certified", res.reason
    assert res.tail["look"] == 1 and res.tail["n_looks"] == 2
    assert res.tail["look_confidence"] == pytest.approx(0.995)
    assert res.confidence == 0.99
    assert res.evidence["n_chains"] == 256
    assert res.upper_bound >= case.ratio_max
    # the same level with one look uses all chains, at the nominal confidence
    one = clone(cert).set_params(looks=1).certify_level(case.system, case.V, 1.0)
    assert one.evidence["n_chains"] == 1024 and "look" not in one.tail
    assert one.upper_bound >= case.ratio_max


def test_looks_run_to_the_last_when_the_first_does_not_decide():
    case = separable_cubic_case(60, random_state=2)
    # just above the exact level: no look certifies (a counterexample or the bound)
    cert = ROACertifier(confidence=0.99, random_state=0, looks=2)
    res = cert.certify_level(case.system, case.V, 1.05 * case.rho_star)
    assert res.status in ("rejected", "inconclusive")
    if res.status == "inconclusive":
        assert res.tail["look"] == 2 and res.evidence["n_chains"] == 1024


def test_to_y_inverts_to_x():
    case = linear_quadratic_case(6, random_state=4)
    region = _region(case)
    x = torch.randn(5, 6, dtype=torch.float64, generator=torch.Generator().manual_seed(0))
    torch.testing.assert_close(region.to_x(region.to_y(x)), x, rtol=1e-12, atol=1e-12)


def test_warm_starts_come_from_the_previous_states():
    case = separable_cubic_case(8, random_state=0)
    region = _region(case, rho=0.5)
    states = np.random.RandomState(0).standard_normal((7, 8)) * 0.1
    sampler = LangevinSampler(warm_share=1.0, linearization_starts=0.0)
    law = sampler._start_law(region, warm_start=(states, 0.5))
    y = law.draw(region, 200, torch.Generator().manual_seed(1))
    x = region.to_x(y).numpy()
    # every start is one of the 7 states (inside the region, so not moved)
    d = np.abs(x[:, None, :] - states[None]).max(axis=2).min(axis=1)
    assert d.max() < 1e-12
    assert len({int(np.argmin(np.abs(xi - states).max(axis=1))) for xi in x}) == 7
    # a higher level scales the states radially by sqrt(rho / rho_previous)
    warm2 = warm_points(_region(case, rho=2.0), (states, 0.5))
    np.testing.assert_allclose(region.to_x(warm2).numpy(), 2.0 * states, rtol=1e-12)
    with pytest.raises(ValueError, match="shape"):
        warm_points(region, (states[:, :3], 0.5))
    with pytest.raises(ValueError, match="positive"):
        warm_points(region, (states, 0.0))


def test_fit_with_warm_start(vdp):
    from roacert.lyapunov import QuadraticLyapunov

    V = QuadraticLyapunov.from_linearization(vdp)
    cert = ROACertifier(warm_start=True, confidence=0.99, random_state=0).fit(vdp, V)
    warm = [r.evidence["warm_started"] for r in cert.results_]
    stages = [r.stage for r in cert.results_]
    assert warm[0] is False and all(warm[1:stages.index("confirm")])
    assert not any(w for w, s in zip(warm, stages, strict=True) if s == "confirm")
    assert 0.97 * 2.304478 <= cert.certified_rho_ <= 2.304478
    assert cert.confirmed_


@pytest.mark.parametrize("gap, status", [(1e-14, "certified"), (1e-6, "inconclusive")])
def test_rounding_tie_above_the_bound_is_not_a_model_failure(gap, status):
    # outside a bump the decay ratio is constant on spheres: the chains tie at the
    # top and the largest value seen elsewhere may exceed the tied bound by rounding
    from roacert import GEVTailEstimator
    from roacert.sampling import SampleResult

    case = linear_quadratic_case(3, random_state=0)
    # the fit's own geometry: with the core limit of the positive definite quadratic
    # V (a region without it certifies nothing, since nothing covers the core)
    region = ROACertifier()._prepare(case.system, case.V)[1].geometry.at_level(1.0)
    assert region.core_rate is not None and region.core_rate < -1.92
    values = np.full(512, -1.92)
    sample = SampleResult(values=values, local_maxima=values.copy(),
                          states=np.zeros((512, 3)), max_observed=-1.92 * (1 - gap),
                          argmax_state=np.zeros(3), counterexample=None, n_steps_run=1,
                          n_evaluations=512, diagnostics={"q_scale": 1.0})
    common = dict(rho=1.0, confidence=0.99, region="sublevel", seed=0, stage="single")
    res = decide(sample, region, BlockMaxima(), GEVTailEstimator(), 0, 0.99, common)
    assert res.status == status, res.reason
    if status == "certified":
        assert res.upper_bound == sample.max_observed > -1.92
    else:
        assert "below a value the sampler observed" in res.reason
