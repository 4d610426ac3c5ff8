"""Chunks in parallel: identical results across n_jobs and joblib backends, Dask included."""

import joblib
import numpy as np
import pytest

from roacert import LangevinSampler, ROACertifier
from roacert._region import Region, preconditioner
from roacert.ground_truth import linear_quadratic_case
from roacert.lyapunov import QuadraticLyapunov
from roacert.systems import ODESystem

FAST = dict(n_steps=40, n_polish_steps=100, chunk_size=30)


def _region(n=6, seed=7, rho=1.0):
    case = linear_quadratic_case(n, random_state=seed)
    return Region(case.system, case.V, rho, transform=preconditioner(case.V, n)), case


def _assert_same(a, b):
    np.testing.assert_array_equal(a.values, b.values)
    np.testing.assert_array_equal(a.local_maxima, b.local_maxima)
    np.testing.assert_array_equal(a.states, b.states)
    np.testing.assert_array_equal(a.argmax_state, b.argmax_state)
    assert a.max_observed == b.max_observed
    assert a.n_evaluations == b.n_evaluations and a.n_steps_run == b.n_steps_run
    assert (a.counterexample is None) == (b.counterexample is None)
    if a.counterexample is not None:
        np.testing.assert_array_equal(a.counterexample, b.counterexample)


def test_n_jobs_gives_bit_identical_results():
    reg, _ = _region()
    a = LangevinSampler(n_chains=90, n_jobs=1, random_state=0, **FAST).sample(reg)
    b = LangevinSampler(n_chains=90, n_jobs=2, random_state=0, **FAST).sample(reg)
    assert a.diagnostics["n_chunks"] == 3
    _assert_same(a, b)
    with joblib.parallel_config(backend="threading", n_jobs=2):
        c = LangevinSampler(n_chains=90, random_state=0, **FAST).sample(reg)
    _assert_same(a, c)


def test_counterexample_result_does_not_depend_on_scheduling():
    system = ODESystem(lambda x: x, dim=3)  # unstable: every chunk finds one
    reg = Region(system, QuadraticLyapunov(np.eye(3)), 1.0)
    a = LangevinSampler(n_chains=90, n_jobs=1, random_state=0, **FAST).sample(reg)
    b = LangevinSampler(n_chains=90, n_jobs=2, random_state=0, **FAST).sample(reg)
    assert a.counterexample is not None
    # the result stops at the first chunk (in chunk order) with a counterexample
    assert a.values.shape == (30,)
    _assert_same(a, b)


@pytest.mark.slow
def test_dask_local_cluster_matches_local_run():
    distributed = pytest.importorskip("distributed")
    reg, case = _region(n=5, seed=8)
    sampler = LangevinSampler(n_chains=300, random_state=0, **dict(FAST, chunk_size=100))
    local = sampler.sample(reg)
    cert_local = ROACertifier(sampler=sampler, random_state=3).certify_level(
        case.system, case.V, 1.0)
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                                  host="127.0.0.1", dashboard_address=None) as cluster, \
            distributed.Client(cluster):
        with joblib.parallel_config(backend="dask"):
            remote = sampler.sample(reg)
            cert_remote = ROACertifier(sampler=sampler, random_state=3).certify_level(
                case.system, case.V, 1.0)
    _assert_same(local, remote)
    assert cert_remote.status == cert_local.status == "certified"
    assert cert_remote.upper_bound == cert_local.upper_bound >= case.ratio_max
    assert cert_remote.max_observed == cert_local.max_observed
