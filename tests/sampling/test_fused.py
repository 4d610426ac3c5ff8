"""The fused linear-quadratic Langevin loop follows the general loop."""

import numpy as np
import pytest
import torch
from fast_settings import FAST_STEPS, region_pair

from roacert import LangevinSampler
from roacert._region import Region
from roacert.ground_truth import linear_quadratic_case
from roacert.lyapunov import QuadraticLyapunov
from roacert.systems import LinearSystem


def _both_loops(monkeypatch, region, **kwargs):
    out = []
    for fused in (True, False):
        monkeypatch.setattr(LangevinSampler, "_fused", fused)
        out.append(LangevinSampler(**kwargs).sample(region))
    return out


@pytest.mark.parametrize("kind", ["sublevel", "boundary"])
@pytest.mark.parametrize("polish, whiten", [(0, True), (200, True), (0, False)])
def test_fused_linear_quadratic_langevin_follows_the_general_loop(monkeypatch, kind, polish,
                                                                  whiten):
    # same seed, same noise, same update rule: the fused span-coordinates step and the
    # general loop (explicit gradient, projection and retraction) give the same
    # trajectories to rounding, with chains on the boundary, inside and retracted;
    # whitened, the step's one product is with Wy (V = |y|^2), unwhitened with [Py | Wy]
    case = linear_quadratic_case(12, random_state=4)
    fast, _ = region_pair(case.system, case.V, kind, whiten=whiten)
    assert fast.path == "linear-quadratic" and fast.sphere == whiten
    a, b = _both_loops(monkeypatch, fast, n_chains=64, n_steps=80, n_polish_steps=polish,
                       random_state=0)
    # the polishing's accept/reject decisions amplify rounding differences a little
    rtol = 1e-11 if polish == 0 else 1e-9
    np.testing.assert_allclose(a.local_maxima, b.local_maxima, rtol=rtol, atol=1e-13)
    np.testing.assert_allclose(a.values, b.values, rtol=rtol, atol=1e-13)
    # near a maximum a value gap eps is a distance of order sqrt(eps)
    tol_x = 1e-9 if polish == 0 else 1e-4
    np.testing.assert_allclose(a.states, b.states, rtol=tol_x, atol=tol_x)
    assert a.n_steps_run == b.n_steps_run and a.n_evaluations == b.n_evaluations
    # the comparison is not vacuous: the chains moved and climbed
    starts = LangevinSampler(n_chains=64, n_steps=0, n_polish_steps=0, dither=0,
                             random_state=0).sample(fast)
    assert np.median(a.local_maxima - starts.local_maxima) > 1e-3 * abs(case.exact(kind, 1.3))


def test_fused_langevin_float32_reaches_the_same_maximum(monkeypatch):
    case = linear_quadratic_case(12, random_state=4)
    exact = case.exact("sublevel", 1.3)
    fast32, _ = region_pair(case.system, case.V, "sublevel", dtype=torch.float32)
    a, b = _both_loops(monkeypatch, fast32, n_chains=128, dtype="float32", random_state=0,
                       **FAST_STEPS)
    for s in (a, b):
        assert s.max_observed <= exact + 1e-12 * abs(exact)
        assert abs(s.local_maxima.max() - exact) <= 1e-5 * abs(exact)


def test_fused_langevin_stops_at_the_same_counterexample(monkeypatch):
    # Vdot >= 0 only in a thin cone around the last axis, which uniform starts miss:
    # the chains climb into it during the Langevin phase
    M = -np.eye(6)
    M[5, 5] = 0.02
    reg = Region(LinearSystem(M), QuadraticLyapunov(np.eye(6)), 1.0)
    assert reg.path == "linear-quadratic"
    a, b = _both_loops(monkeypatch, reg, n_chains=64, linearization_starts=0.0,
                       random_state=3)
    assert a.counterexample is not None
    np.testing.assert_allclose(a.counterexample, b.counterexample, rtol=1e-10)
    assert 0 < a.n_steps_run == b.n_steps_run < 300
    x = a.counterexample
    assert x @ x <= 1.0 and x @ (M.T + M) @ x >= 0
