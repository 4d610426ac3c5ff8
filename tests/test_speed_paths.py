"""Closed-form evaluation paths, float32 chains, chunking and error paths of the sampler."""

import numpy as np
import pytest
import torch

from roacert import LangevinSampler
from roacert._region import Region, preconditioner
from roacert.exceptions import NonFiniteValueError, UnboundedLevelSetError
from roacert.ground_truth import linear_quadratic_case, separable_cubic_case
from roacert.lyapunov import QuadraticLyapunov
from roacert.sampling._starts import uniform_starts
from roacert.systems import LinearSystem, ODESystem

FAST = dict(n_steps=60, n_polish_steps=200)


def _cubic_system(M):
    Mt = torch.tensor(np.array(M))

    def f(x):
        return x @ Mt.to(x).T - x ** 3 + 0.3 * torch.sin(x[:, :1]) * x

    return ODESystem(f, dim=M.shape[0], name="cubic")


def _pair(system, V, kind, rho=1.3, dtype=torch.float64, whiten=True):
    T = preconditioner(V, system.dim) if whiten else None
    fast = Region(system, V, rho, kind=kind, transform=T, dtype=dtype)
    ref = Region(system, V, rho, kind=kind, transform=T, dtype=dtype, structure="none")
    return fast, ref


@pytest.mark.parametrize("kind", ["sublevel", "boundary"])
@pytest.mark.parametrize("linear, whiten", [(True, True), (True, False), (False, True),
                                           (False, False)])
def test_closed_form_matches_autograd(kind, linear, whiten):
    case = linear_quadratic_case(9, random_state=3)
    system = case.system if linear else _cubic_system(case.system.M)
    fast, ref = _pair(system, case.V, kind, whiten=whiten)
    assert fast.path == ("linear-quadratic" if linear else "quadratic")
    # whitening makes V = |y|^2: the linear-quadratic product is with Wy alone
    assert fast.sphere == (linear and whiten)
    assert ref.path == "autograd"
    g = torch.Generator().manual_seed(1)
    y = uniform_starts(ref, 40, g)
    for a, b in zip(fast.evaluate(y), ref.evaluate(y), strict=True):
        np.testing.assert_allclose(a.numpy(), b.numpy(), rtol=1e-11, atol=1e-13)
    # retraction (exact radial scaling for quadratic V) and the fused step
    y_out = y * torch.linspace(0.01, 2.5, 40, dtype=torch.float64)[:, None]
    np.testing.assert_allclose(fast.retract(y_out).numpy(), ref.retract(y_out).numpy(),
                               rtol=1e-11, atol=1e-14)
    fused = fast.retract_evaluate(y_out)
    yr = ref.retract(y_out)
    np.testing.assert_allclose(fused[0].numpy(), yr.numpy(), rtol=1e-11, atol=1e-14)
    for a, b in zip(fused[1:], ref.evaluate(yr), strict=True):
        np.testing.assert_allclose(a.numpy(), b.numpy(), rtol=1e-10, atol=1e-12)
    u = y / torch.linalg.vector_norm(y, dim=1, keepdim=True)
    np.testing.assert_allclose(fast.radial_crossing(u).numpy(), ref.radial_crossing(u).numpy(),
                               rtol=1e-11)


def test_subclass_overriding_call_takes_the_autograd_path():
    class Shifted(LinearSystem):
        def __call__(self, x):
            return super().__call__(x) - 0.1 * x ** 3

    class Quartic(QuadraticLyapunov):
        def __call__(self, x):
            return super().__call__(x) + (x ** 4).sum(dim=-1)

    M = LinearSystem.random_dense(4, random_state=0).M
    V = QuadraticLyapunov.from_linearization(LinearSystem(M))
    assert Region(Shifted(M), V, 1.0).path == "quadratic"
    assert Region(Shifted(M), Quartic(V.P), 1.0).path == "autograd"
    assert Shifted(M).linear_part() is None and Quartic(V.P).quadratic_form() is None


@pytest.mark.parametrize("kind", ["sublevel", "boundary"])
def test_sampler_paths_reach_the_same_maximum(kind):
    case = linear_quadratic_case(12, random_state=4)
    exact = case.exact(kind, 1.3)
    fast, ref = _pair(case.system, case.V, kind)
    a = LangevinSampler(n_chains=64, random_state=0, **FAST).sample(fast)
    b = LangevinSampler(n_chains=64, random_state=0, **FAST).sample(ref)
    assert a.diagnostics["path"] == "linear-quadratic" and b.diagnostics["path"] == "autograd"
    for s in (a, b):
        assert abs(s.local_maxima.max() - exact) <= 1e-8 * abs(exact)
        assert s.max_observed <= exact + 1e-12 * abs(exact)
    # same seed, same algorithm: trajectories agree up to rounding for a while, the
    # distributions of the results agree
    assert abs(np.median(a.values) - np.median(b.values)) <= 1e-3 * abs(exact)


@pytest.mark.parametrize("kind", ["sublevel", "boundary"])
def test_quadratic_path_without_whitening_skips_identity_products(kind):
    # V = |x|^2: no whitening, P = I, so x = y and x P = x with no product at all;
    # the values, gradients and normals still equal the autograd path's
    case = separable_cubic_case(8, random_state=1)
    fast, ref = _pair(case.system, case.V, kind, rho=0.8 * case.rho_star)
    assert fast.path == "quadratic" and fast._evaluation.TP is None and fast._evaluation.P is None
    g = torch.Generator().manual_seed(2)
    y = uniform_starts(ref, 30, g)
    for a, b in zip(fast.evaluate(y), ref.evaluate(y), strict=True):
        np.testing.assert_allclose(a.numpy(), b.numpy(), rtol=1e-11, atol=1e-13)
    y_out = y * torch.linspace(0.01, 2.5, 30, dtype=torch.float64)[:, None]
    fused = fast.retract_evaluate(y_out)
    yr = ref.retract(y_out)
    np.testing.assert_allclose(fused[0].numpy(), yr.numpy(), rtol=1e-11, atol=1e-14)
    for a, b in zip(fused[1:], ref.evaluate(yr), strict=True):
        np.testing.assert_allclose(a.numpy(), b.numpy(), rtol=1e-10, atol=1e-12)
    # with an identity P the points are their own x P (one tensor, scaled once)
    x, xP = fast._evaluation.products(fast, y)
    assert x is y and xP is y


def test_separable_cubic_quadratic_path_is_exact():
    case = separable_cubic_case(6, random_state=0)
    rho = 0.5 * case.rho_star
    fast = Region(case.system, case.V, rho, transform=preconditioner(case.V, 6))
    assert fast.path == "quadratic"
    s = LangevinSampler(n_chains=128, random_state=0, **FAST).sample(fast)
    exact = case.exact("sublevel", rho)
    assert s.max_observed <= exact + 1e-10 * abs(exact)
    assert abs(s.local_maxima.max() - exact) <= 1e-6 * abs(exact)


@pytest.mark.parametrize("kind", ["sublevel", "boundary"])
def test_float32_results_are_reevaluated_in_float64(kind):
    case = linear_quadratic_case(10, random_state=5)
    rho = 1.3
    exact = case.exact(kind, rho)
    T = preconditioner(case.V, 10)
    reg32 = Region(case.system, case.V, rho, kind=kind, transform=T, dtype=torch.float32)
    s = LangevinSampler(n_chains=128, dtype="float32", random_state=0, **FAST).sample(reg32)
    assert s.values.dtype == np.float64
    # every reported value is the float64 reference value at the reported state
    x = torch.as_tensor(s.states)
    from roacert.lyapunov import lie_derivative
    v, vdot = lie_derivative(case.system, case.V, x)
    q = (vdot / v if kind == "sublevel" else vdot).numpy()
    np.testing.assert_array_equal(s.local_maxima, q)
    # states lie in the region in float64 (to the retraction's 1e-13), not only in float32
    assert np.all(v.numpy() <= rho * (1 + 1e-12))
    if kind == "boundary":
        np.testing.assert_allclose(v.numpy(), rho, rtol=1e-12)
    # accuracy check: float32 chains still locate the maximum to float32 precision
    # and never report a value above it
    assert s.max_observed <= exact + 1e-12 * abs(exact)
    assert abs(s.local_maxima.max() - exact) <= 1e-5 * abs(exact)


def test_chunks_are_independent_runs_with_child_seeds():
    case = linear_quadratic_case(6, random_state=6)
    fast, _ = _pair(case.system, case.V, "sublevel")
    sampler = LangevinSampler(n_chains=100, chunk_size=30, random_state=0, **FAST)
    assert sampler.chunk_sizes(6) == [25, 25, 25, 25]
    a = sampler.sample(fast)
    b = sampler.sample(fast)
    np.testing.assert_array_equal(a.values, b.values)
    assert a.values.shape == (100,) and a.states.shape == (100, 6)
    assert a.diagnostics["n_chunks"] == 4 and a.diagnostics["chunk_sizes"] == [25] * 4
    assert a.n_evaluations > 100 * FAST["n_steps"]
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


def test_a_region_on_another_device_than_the_sampler_is_refused():
    case = linear_quadratic_case(6, random_state=0)
    region = Region(case.system, case.V, 1.0)
    with pytest.raises(ValueError, match="region lives on cpu and the sampler's device is "
                                         "'meta'"):
        LangevinSampler(n_chains=100, device="meta").sample(region)


def test_nonfinite_values_name_the_state():
    def f(x):
        out = -x.clone()
        bad = x[:, 0] > 0.3
        return torch.where(bad[:, None], torch.full_like(x, float("nan")), out)

    system = ODESystem(f, dim=3)
    reg = Region(system, QuadraticLyapunov(np.eye(3)), 1.0)
    with pytest.raises(NonFiniteValueError, match=r"not finite at x = \["):
        LangevinSampler(n_chains=32, random_state=0, **FAST).sample(reg)

    class InfV:
        dim = 2

        def __call__(self, x):
            r2 = (x ** 2).sum(dim=-1)
            return r2 / (1.0 - (x[:, 0] > 0.5).to(x.dtype))  # division by zero: inf

    reg = Region(ODESystem(lambda x: -x, dim=2), InfV(), 1.0)
    y = torch.tensor([[0.7, 0.1]], dtype=torch.float64)
    with pytest.raises(NonFiniteValueError, match="0.7"):
        reg.evaluate(y)


class _Saturating:
    """``V = x1^2 + x2^2 / (1 + x2^2)``: not radially unbounded along the x2 axis."""

    dim = 2

    def __call__(self, x):
        return x[:, 0] ** 2 + x[:, 1] ** 2 / (1 + x[:, 1] ** 2)


def test_escaping_chain_is_reported():
    reg = Region(ODESystem(lambda x: -x, dim=2), _Saturating(), 2.0)
    # a state on the x2 axis: V < 1 < rho however far the ray is followed
    with pytest.raises(UnboundedLevelSetError, match="escaped"):
        reg.check_bounded(torch.tensor([[1e-9, 3.0]], dtype=torch.float64), radius=1.0)
    # bounded directions pass
    reg.check_bounded(torch.tensor([[0.5, 0.5], [1.0, -0.1]], dtype=torch.float64), radius=1.0)
    # start rays that never cross are reported before any chain moves
    with pytest.raises(UnboundedLevelSetError):
        reg.radial_crossing(torch.tensor([[0.0, 1.0]], dtype=torch.float64))


def test_sampler_reports_chains_escaping_to_infinity():
    # chains climb Vdot / V towards the x2 axis, where {V <= 2} is unbounded
    # (the seeded start rays include the x2 axis itself: either message names it)
    reg = Region(ODESystem(lambda x: -x, dim=2), _Saturating(), 2.0)
    with pytest.raises(UnboundedLevelSetError, match="escaped|stays below"):
        LangevinSampler(n_chains=64, random_state=0, **FAST).sample(reg)


def test_float32_newton_retraction_converges_to_float32_precision():
    case = linear_quadratic_case(7, random_state=9)
    T = preconditioner(case.V, 7)
    reg = Region(case.system, case.V, 1.4, kind="boundary", transform=T,
                 dtype=torch.float32, structure="none")
    g = torch.Generator().manual_seed(0)
    y = torch.randn(32, 7, generator=g, dtype=torch.float32)
    yr = reg.retract(y, n_newton=6)
    v = case.V(reg.to_x(yr).double()).numpy()
    np.testing.assert_allclose(v, 1.4, rtol=1e-5)
    # points already on the level: one check, no further Newton iterations
    calls = []

    class Counting:
        dim = 7

        def __call__(self, x):
            calls.append(1)
            return case.V(x)

    reg_c = Region(case.system, Counting(), 1.4, kind="boundary", transform=T,
                   dtype=torch.float32)
    reg_c.retract(yr)
    assert len(calls) <= 3


@pytest.mark.parametrize("kind", ["sublevel", "boundary"])
def test_float32_certificate_is_valid_and_tight(kind):
    from roacert import ROACertifier

    case = linear_quadratic_case(10, random_state=10)
    exact = case.exact(kind, 1.2)
    res = ROACertifier(sampler=LangevinSampler(dtype="float32"), region=kind,
                       random_state=0).certify_level(case.system, case.V, 1.2)
    assert res.status == "certified", res.reason
    # the chains' bound (the reported one is floored at the limit at the origin,
    # which on the sublevel set of a linear system is this exact value)
    assert exact <= res.tail["upper_bound_chains"] <= res.upper_bound
    assert res.upper_bound <= exact + 0.05 * abs(exact)
    assert res.max_observed <= exact + 1e-12 * abs(exact)


class _Quartic:
    """``V = |x|^2 + |x|^4``: not homogeneous, so the radial guess misses."""

    dim = 6

    def __call__(self, x):
        r2 = (x ** 2).sum(dim=1)
        return r2 + r2 ** 2


@pytest.mark.parametrize("kind", ["sublevel", "boundary"])
@pytest.mark.parametrize("quartic", [False, True])
def test_fused_autograd_retract_evaluate_equals_retract_then_evaluate(kind, quartic):
    case = linear_quadratic_case(6, random_state=5)
    V = _Quartic() if quartic else case.V
    reg = Region(case.system, V, 1.3, kind=kind, structure="none",
                 transform=None if quartic else preconditioner(case.V, 6))
    assert reg.path == "autograd"
    g = torch.Generator().manual_seed(2)
    y = uniform_starts(reg, 200, g)
    # a mix of points outside, inside and inside the excluded core
    y = y * torch.cat([torch.full((80,), 1.2), torch.full((80,), 0.7),
                       torch.full((40,), 1e-5)]).to(torch.float64)[:, None]
    fused = reg.retract_evaluate(y)
    y_ref = reg.retract(y)
    ref = (y_ref,) + reg.evaluate(y_ref)
    for a, b in zip(fused, ref, strict=True):
        torch.testing.assert_close(a, b, rtol=1e-10, atol=1e-12)
    v = V(reg.to_x(fused[0]))
    if kind == "boundary":
        torch.testing.assert_close(v, torch.full_like(v, 1.3), rtol=1e-12, atol=0)
    else:
        assert torch.all(v <= 1.3 * (1 + 1e-12))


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
    fast, _ = _pair(case.system, case.V, kind, whiten=whiten)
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
    fast32, _ = _pair(case.system, case.V, "sublevel", dtype=torch.float32)
    a, b = _both_loops(monkeypatch, fast32, n_chains=128, dtype="float32", random_state=0,
                       **FAST)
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


def test_gaussian_noise_streams_do_not_depend_on_threads():
    from roacert.sampling._noise import GaussianNoise

    draws = []
    for concurrent in (True, False):
        g = torch.Generator().manual_seed(5)
        noise = GaussianNoise(g, 256, 300)
        noise.concurrent = concurrent
        draws.append(torch.stack([noise.draw().clone() for _ in range(3)]))
    torch.testing.assert_close(draws[0], draws[1], rtol=0, atol=0)
    d = draws[0]
    # the two halves are different streams, and every draw is fresh
    assert not torch.equal(d[0, :128], d[0, 128:])
    assert not torch.equal(d[0], d[1])
    # standard normal: 230400 draws, so the mean is within 5 / sqrt(n) = 0.0104 and
    # the variance within 5 sqrt(2 / n) = 0.0147 of their values (5 sigma)
    n = d.numel()
    assert abs(float(d.mean())) < 5 / np.sqrt(n)
    assert abs(float(d.var()) - 1.0) < 5 * np.sqrt(2 / n)


@pytest.mark.parametrize("kind", ["sublevel", "boundary"])
def test_unwhitened_autograd_path_skips_the_maps_and_matches_the_closed_form(kind):
    case = linear_quadratic_case(7, random_state=8)
    fast = Region(case.system, case.V, 1.3, kind=kind)
    ref = Region(case.system, case.V, 1.3, kind=kind, structure="none")
    assert ref._identity and ref.path == "autograd"
    whitened = Region(case.system, case.V, 1.3, kind=kind, structure="none",
                      transform=preconditioner(case.V, 7))
    assert not whitened._identity
    g = torch.Generator().manual_seed(4)
    y = uniform_starts(ref, 50, g) * torch.linspace(0.5, 1.5, 50, dtype=torch.float64)[:, None]
    assert ref.to_x(y) is y and ref.to_y(y) is y
    for a, b in zip(fast.retract_evaluate(y), ref.retract_evaluate(y), strict=True):
        torch.testing.assert_close(a, b, rtol=1e-10, atol=1e-12)


def test_sphere_needs_the_whitening_to_make_V_the_squared_norm():
    case = linear_quadratic_case(8, random_state=2)
    T = preconditioner(case.V, 8)
    Py = T.T @ case.V.quadratic_form() @ T
    assert np.max(np.abs(Py - np.eye(8))) < 1e-12
    assert Region(case.system, case.V, 1.3, transform=T).sphere
    # a whitening off by 1e-6 is not a sphere: the path keeps the product with Py
    # and still matches automatic differentiation
    T_off = T * (1 + 1e-6)
    fast = Region(case.system, case.V, 1.3, transform=T_off)
    ref = Region(case.system, case.V, 1.3, transform=T_off, structure="none")
    assert fast.path == "linear-quadratic" and not fast.sphere
    y = uniform_starts(ref, 30, torch.Generator().manual_seed(0))
    for a, b in zip(fast.evaluate(y), ref.evaluate(y), strict=True):
        np.testing.assert_allclose(a.numpy(), b.numpy(), rtol=1e-11, atol=1e-13)
    # an identity candidate without whitening is a sphere too (T = I, P = I)
    assert Region(LinearSystem(case.system.M), QuadraticLyapunov(np.eye(8)), 1.0).sphere


def test_gaussian_noise_is_one_normal_call_per_stream_in_any_destination():
    from roacert.sampling._noise import GaussianNoise

    # block-wise filling (for the cache) consumes each stream as one normal_ call
    # on its half would, and a float64 destination receives the same numbers cast
    n, dim = 40, 3301
    g = torch.Generator().manual_seed(9)
    noise = GaussianNoise(g, n, dim)
    noise.block = 4096
    d1 = noise.draw().clone()
    d2 = noise.draw(out=torch.empty(n, dim, dtype=torch.float64))
    d3 = torch.empty(n, dim)
    assert noise.draw(out=d3) is d3
    g_ref = torch.Generator().manual_seed(9)
    seed = int(torch.randint(0, 2**62, (1,), generator=g_ref))
    second = torch.Generator().manual_seed(seed)
    for d in (d1, d2.float(), d3):
        first = torch.empty(n // 2, dim).normal_(generator=g_ref)
        rest = torch.empty(n - n // 2, dim).normal_(generator=second)
        torch.testing.assert_close(d, torch.cat([first, rest]), rtol=0, atol=0)
    assert d2.dtype == torch.float64
