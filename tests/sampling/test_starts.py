"""Starts: uniform in the ball, seeded rays along the linearization, warm starts."""

import numpy as np
import pytest
import torch
from fast_settings import whitened_region

from roacert import LangevinSampler, ROACertifier
from roacert._region import Region, preconditioner
from roacert.ground_truth import separable_cubic_case
from roacert.lyapunov import QuadraticLyapunov
from roacert.sampling._starts import uniform_starts, warm_points
from roacert.systems import LinearSystem


def test_sublevel_starts_are_uniform_in_the_ball():
    """The start radius is ``max(w, 1e-3) ** (1 / d)`` with ``w`` uniform.

    On a sphere (V = |y|^2, rho = 1) the crossing is 1 along every ray, so |y|^d
    is uniform on [1e-3, 1]: a KS test of 4000 starts (p = 0.9 here) rejects a
    radius of ``w`` itself (p ~ 0). Elsewhere a wrong exponent moves only one chain
    of 64 by 2e-9 (test_fused_linear_quadratic_langevin_follows_the_general_loop).
    """
    from scipy import stats

    d = 5
    V = QuadraticLyapunov(np.eye(d))
    region = Region(LinearSystem(-np.eye(d)), V, 1.0, transform=preconditioner(V, d))
    assert region.sphere
    y = uniform_starts(region, 4000, torch.Generator().manual_seed(0))
    r = torch.linalg.vector_norm(y, dim=1).numpy()
    assert r.max() <= 1.0 + 1e-12
    assert stats.kstest(r ** d, "uniform").pvalue > 1e-3


def test_seed_rays_rank_by_the_value_at_the_level():
    case = separable_cubic_case(30, random_state=0)
    region = whitened_region(case, rho=0.99 * case.rho_star)
    rays = LangevinSampler(n_seed_directions=5).seed_rays(region)
    assert rays.shape == (5, 30)
    # the best ray is the axis U e_i of the smallest level a_i / b_i
    i = int(np.argmin(case.system.a / case.system.b))
    axis = case.system.U[:, i]
    assert abs(float(rays[0].numpy() @ axis)) > 1 - 1e-9
    assert LangevinSampler(linearization_starts=0.0).seed_rays(region) is None


def test_seeded_share_is_the_parameter():
    case = separable_cubic_case(40, random_state=1)
    region = whitened_region(case)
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
    region = whitened_region(case, rho=rho)
    exact = 2 * np.max(case.system.b * rho - case.system.a)  # sup of Vdot / V
    res = LangevinSampler(n_chains=512, random_state=0).sample(region)
    assert res.local_maxima.max() >= exact - 1e-6 * abs(exact)
    assert res.max_observed <= exact + 1e-9 * abs(exact)


# above ten dimensions the default fit explores; N = 100 is the instance of
# benchmarks/scalability.py (its sampler is checked above by default)
@pytest.mark.parametrize("n", [20, pytest.param(100, marks=pytest.mark.slow)])
def test_cubic_scalability_instance_is_not_falsely_certified(n):
    case = separable_cubic_case(n, random_state=0)
    cert = ROACertifier(confidence=0.99, random_state=0).fit(case.system, case.V)
    assert 0.95 * case.rho_star <= cert.certified_rho_ <= case.rho_star


def test_warm_starts_come_from_the_previous_states():
    case = separable_cubic_case(8, random_state=0)
    region = whitened_region(case, rho=0.5)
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
    warm2 = warm_points(whitened_region(case, rho=2.0), (states, 0.5))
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
