"""Chunked sampling: independent runs with child seeds, the largest value reported."""

import numpy as np
from fast_settings import FAST_STEPS, region_pair

from roacert import LangevinSampler
from roacert._region import Region, preconditioner
from roacert.ground_truth import linear_quadratic_case
from roacert.lyapunov import QuadraticLyapunov
from roacert.systems import LinearSystem


def test_chunks_are_independent_runs_with_child_seeds():
    case = linear_quadratic_case(6, random_state=6)
    fast, _ = region_pair(case.system, case.V, "sublevel")
    sampler = LangevinSampler(n_chains=100, chunk_size=30, random_state=0, **FAST_STEPS)
    assert sampler.chunk_sizes(6) == [25, 25, 25, 25]
    a = sampler.sample(fast)
    b = sampler.sample(fast)
    np.testing.assert_array_equal(a.values, b.values)
    assert a.values.shape == (100,) and a.states.shape == (100, 6)
    assert a.diagnostics["n_chunks"] == 4 and a.diagnostics["chunk_sizes"] == [25] * 4
    assert a.n_evaluations > 100 * FAST_STEPS["n_steps"]
    # chunks see different noise: their results differ
    assert not np.array_equal(a.values[:25], a.values[25:50])
    # the automatic layout follows the memory budget only
    auto = LangevinSampler(n_chains=4096, memory_budget=2**26)
    sizes = auto.chunk_sizes(2000)
    assert sum(sizes) == 4096 and max(sizes) * 24 * 2000 * 8 <= 2**26 * 1.01
    assert LangevinSampler(n_chains=4096, dtype="float32", memory_budget=2**26).chunk_sizes(
        2000) == LangevinSampler(n_chains=4096, memory_budget=2**27).chunk_sizes(2000)
    assert LangevinSampler(n_chains=1024).chunk_sizes(500) == [1024]
    # "auto" is 512 MiB on the CPU
    assert LangevinSampler(n_chains=4096).chunk_sizes(2000) == LangevinSampler(
        n_chains=4096, memory_budget=512 * 2**20).chunk_sizes(2000) == [1366, 1365, 1365]


def test_chunked_sample_max_observed_is_the_largest_value_reported():
    """L05, through LangevinSampler.sample with several chunks."""
    A = np.array([[-1.0, 3.0, 0.0], [-3.0, -1.0, 0.5], [0.0, 0.0, -2.0]])
    system = LinearSystem(A)
    V = QuadraticLyapunov.from_linearization(system)
    region = Region(system, V, 1.0, transform=preconditioner(V, 3))
    res = LangevinSampler(n_chains=128, chunk_size=32, n_steps=20, n_polish_steps=0,
                          linearization_starts=0.0, random_state=0).sample(region)
    assert res.diagnostics["n_chunks"] == 4 and res.counterexample is None
    assert res.max_observed >= res.values.max()
    assert res.max_observed >= res.local_maxima.max()
