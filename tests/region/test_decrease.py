"""The monitored decrease of maps and the margin kappa on every evaluation path."""

import numpy as np
import pytest
import torch

from roacert._region import Region, linearization_directions, preconditioner
from roacert._region._decrease import decrease
from roacert.ground_truth import (
    discrete_linear_quadratic_case,
    linear_quadratic_case,
    scaled_normal_map_case,
)
from roacert.lyapunov import PolynomialLyapunov, QuadraticLyapunov
from roacert.systems import DiscreteSystem


class _Opaque:
    """The same map without its structure hooks (the quadratic path, not the linear one)."""

    time = "discrete"

    def __init__(self, system):
        self.system, self.dim = system, system.dim

    def __call__(self, x):
        return self.system(x)


def _paths(system, V, kappa):
    T = preconditioner(V, system.dim)
    return {st: Region(system, V, 1.0, transform=T, structure=st, kappa=kappa)
            for st in ("auto", "none")}


@pytest.mark.parametrize("kappa", [0.0, 0.2])
@pytest.mark.parametrize("case_of", ["linear", "opaque", "scaled"])
def test_paths_agree_on_maps(case_of, kappa):
    if case_of == "scaled":
        case = scaled_normal_map_case(4, random_state=1)
        system = case.system
    else:
        case = discrete_linear_quadratic_case(4, random_state=1)
        system = case.system if case_of == "linear" else _Opaque(case.system)
    regions = _paths(system, case.V, kappa)
    expected = {"linear": "linear-quadratic", "opaque": "quadratic", "scaled": "quadratic"}
    assert regions["auto"].path == expected[case_of]
    assert regions["none"].path == "autograd"
    y = torch.randn(9, 4, dtype=torch.float64, generator=torch.Generator().manual_seed(0))
    y = 0.4 * y
    q1, g1, v1, n1 = regions["auto"].evaluate(y)
    q2, g2, v2, n2 = regions["none"].evaluate(y)
    torch.testing.assert_close(q1, q2, rtol=1e-10, atol=1e-12)
    torch.testing.assert_close(g1, g2, rtol=1e-9, atol=1e-11)
    torch.testing.assert_close(v1, v2, rtol=1e-12, atol=1e-14)
    # the ratio itself, from its definition
    x = regions["none"].to_x(y)
    with torch.no_grad():
        r = (case.V(system(x)) - case.V(x)) / case.V(x) + kappa
    torch.testing.assert_close(q2, r, rtol=1e-12, atol=1e-13)


def test_map_gradient_matches_finite_differences():
    case = scaled_normal_map_case(3, random_state=2)
    V = PolynomialLyapunov.from_terms({"2,0,0": 1.0, "0,2,0": 1.0, "0,0,2": 1.0,
                                       "4,0,0": 0.3}, dim=3)
    region = Region(case.system, V, 1.0, kappa=0.1)
    assert region.path == "autograd"
    y = torch.tensor([[0.3, -0.2, 0.1]], dtype=torch.float64)
    q, g, _, _ = region.evaluate(y)
    h = 1e-6
    fd = [(region.evaluate(y + h * e, need_grad=False)[0]
           - region.evaluate(y - h * e, need_grad=False)[0]) / (2 * h)
          for e in torch.eye(3, dtype=torch.float64)[:, None, :]]
    np.testing.assert_allclose(g[0].numpy(), torch.cat(fd).numpy(), rtol=1e-6, atol=1e-8)


def test_continuous_kappa_shifts_every_path_by_kappa():
    case = linear_quadratic_case(3, random_state=0)
    y = 0.3 * torch.randn(5, 3, dtype=torch.float64, generator=torch.Generator().manual_seed(1))
    for st in ("auto", "none"):
        base = Region(case.system, case.V, 1.0, structure=st)
        shifted = Region(case.system, case.V, 1.0, structure=st, kappa=0.25)
        q0, g0, _, _ = base.evaluate(y)
        q1, g1, _, _ = shifted.evaluate(y)
        torch.testing.assert_close(q1, q0 + 0.25, rtol=0, atol=1e-14)
        torch.testing.assert_close(g1, g0, rtol=1e-12, atol=1e-13)


def test_decrease_without_margin_is_the_lie_derivative():
    from roacert.lyapunov import lie_derivative

    case = linear_quadratic_case(3, random_state=0)
    x = torch.randn(4, 3, dtype=torch.float64)
    v, num, gv, _ = decrease(case.system, case.V, x)
    v0, vdot0, gv0 = lie_derivative(case.system, case.V, x, return_grad=True)
    assert torch.equal(v, v0) and torch.equal(num, vdot0) and torch.equal(gv, gv0)


def test_map_pencil_gives_the_core_rate():
    case = discrete_linear_quadratic_case(5, random_state=3)
    A, H = case.system.linear_part(), case.V.hessian_at_origin()
    values, _ = linearization_directions(A, H, preconditioner(case.V, 5),
                                         return_values=True, discrete=True)
    assert np.isclose(values[0], case.ratio_max, rtol=1e-10)


def test_counterexample_says_which_condition_failed():
    case = scaled_normal_map_case(2, random_state=0)
    region = Region(case.system, case.V, 2.0 * case.rho_star(), kappa=0.0)
    assert region.condition == "V(F(x)) >= V(x)"
    F = case.system.F
    top = F.Q[:, int(np.argmax(np.abs(F.a)))]  # the direction of a_max
    y = torch.as_tensor(top * np.sqrt(1.9 * case.rho_star()))
    np.testing.assert_allclose(region.verify_counterexample(y), y.numpy())
    assert region.verify_counterexample(0.5 * y) is None  # below rho_star: decreasing
    assert Region(case.system, case.V, 1.0, kappa=0.1).condition.startswith(
        "V(F(x)) - V(x) >= -kappa V(x)")


def _bump_candidate(c=1.0, center=0.5, width=0.1):
    """``|x|^2`` plus a bump on the first axis: behind the bump a ray leaves the star set."""

    def V(x):
        d = x - torch.tensor([center, 0.0], dtype=x.dtype)
        return (x * x).sum(dim=1) + c * torch.exp(-(d * d).sum(dim=1) / width ** 2)

    V.hessian_at_origin = lambda: 2.0 * np.eye(2) + _bump_hessian(c, center, width)
    return V


def _bump_hessian(c, center, width):
    e = np.exp(-center ** 2 / width ** 2)
    H = -2 * c * e / width ** 2 * np.eye(2)
    H[0, 0] += c * e * 4 * center ** 2 / width ** 4
    return H


def test_successor_outside_the_star_set_is_a_counterexample():
    theta = 0.6
    R = 0.9 * np.array([[np.cos(theta), -np.sin(theta)], [np.sin(theta), np.cos(theta)]])
    F = DiscreteSystem(lambda x: x @ torch.as_tensor(R, dtype=x.dtype).T, dim=2)
    V = _bump_candidate()
    # the bump at (0.5, 0) is the vanishing exp(-25) at the origin: V(0) = 1.4e-11
    V0 = lambda x: V(x) - V(torch.zeros(1, 2, dtype=x.dtype))  # noqa: E731
    region = Region(F, V0, 1.0)
    # x at angle -theta maps onto the first axis at radius 0.855, behind the bump
    x = 0.95 * np.array([np.cos(-theta), np.sin(-theta)])
    out = region.escape_counterexample(x[None, :])
    np.testing.assert_allclose(out, x)
    # a state whose successor stays in front of every bump: no counterexample
    assert region.escape_counterexample((0.3 * x)[None, :]) is None
    # a quadratic candidate: ellipsoids are star-shaped, nothing to check
    assert Region(F, QuadraticLyapunov(np.eye(2)), 1.0).escape_counterexample(
        x[None, :]) is None
