"""Evaluations of the monitored quantity: closed forms, autograd, float32, non-finite values."""

import numpy as np
import pytest
import torch
from fast_settings import FAST_STEPS, region_pair

from roacert import LangevinSampler
from roacert._region import Region, preconditioner
from roacert.exceptions import NonFiniteValueError
from roacert.ground_truth import linear_quadratic_case, separable_cubic_case
from roacert.lyapunov import QuadraticLyapunov
from roacert.sampling._starts import uniform_starts
from roacert.systems import LinearSystem, ODESystem


def _cubic_system(M):
    Mt = torch.tensor(np.array(M))

    def f(x):
        return x @ Mt.to(x).T - x ** 3 + 0.3 * torch.sin(x[:, :1]) * x

    return ODESystem(f, dim=M.shape[0], name="cubic")


class _Quartic:
    """``V = |x|^2 + |x|^4``: not homogeneous, so the radial guess misses."""

    dim = 6

    def __call__(self, x):
        r2 = (x ** 2).sum(dim=1)
        return r2 + r2 ** 2




@pytest.mark.parametrize("kind", ["sublevel", "boundary"])
@pytest.mark.parametrize("linear, whiten", [(True, True), (True, False), (False, True),
                                           (False, False)])
def test_closed_form_matches_autograd(kind, linear, whiten):
    case = linear_quadratic_case(9, random_state=3)
    system = case.system if linear else _cubic_system(case.system.M)
    fast, ref = region_pair(system, case.V, kind, whiten=whiten)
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
def test_quadratic_path_without_whitening_skips_identity_products(kind):
    # V = |x|^2: no whitening, P = I, so x = y and x P = x with no product at all;
    # the values, gradients and normals still equal the autograd path's
    case = separable_cubic_case(8, random_state=1)
    fast, ref = region_pair(case.system, case.V, kind, rho=0.8 * case.rho_star)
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
    s = LangevinSampler(n_chains=128, random_state=0, **FAST_STEPS).sample(fast)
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
    s = LangevinSampler(n_chains=128, dtype="float32", random_state=0, **FAST_STEPS).sample(reg32)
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


def test_nonfinite_values_name_the_state():
    def f(x):
        out = -x.clone()
        bad = x[:, 0] > 0.3
        return torch.where(bad[:, None], torch.full_like(x, float("nan")), out)

    system = ODESystem(f, dim=3)
    reg = Region(system, QuadraticLyapunov(np.eye(3)), 1.0)
    with pytest.raises(NonFiniteValueError, match=r"not finite at x = \["):
        LangevinSampler(n_chains=32, random_state=0, **FAST_STEPS).sample(reg)

    class InfV:
        dim = 2

        def __call__(self, x):
            r2 = (x ** 2).sum(dim=-1)
            return r2 / (1.0 - (x[:, 0] > 0.5).to(x.dtype))  # division by zero: inf

    reg = Region(ODESystem(lambda x: -x, dim=2), InfV(), 1.0)
    y = torch.tensor([[0.7, 0.1]], dtype=torch.float64)
    with pytest.raises(NonFiniteValueError, match="0.7"):
        reg.evaluate(y)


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


def test_polynomial_term_keys_get_a_clear_error():
    from roacert.lyapunov import PolynomialLyapunov

    for key in ("x^2", "2.0,0"):
        with pytest.raises(ValueError, match="not of the form 'i,j,...'"):
            PolynomialLyapunov.from_terms({key: 1.0, "0,2": 1.0}, 2)
