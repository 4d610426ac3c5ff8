"""Region geometry: projection, retraction, levels, unbounded level sets, the y/x maps."""

import numpy as np
import pytest
import torch
from fast_settings import whitened_region
from scipy.optimize import brentq

from roacert import LangevinSampler
from roacert._region import Region, preconditioner
from roacert.exceptions import UnboundedLevelSetError
from roacert.ground_truth import linear_quadratic_case, separable_cubic_case
from roacert.lyapunov import QuadraticLyapunov
from roacert.sampling._starts import uniform_starts
from roacert.systems import LinearSystem, ODESystem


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


def test_naive_radial_rescale_would_stall_projection_does_not():
    # Q = I makes the gradient of Vdot on {V = rho} radial-heavy; a rescale-only
    # update cancels a radial gradient, so its chains only diffuse. Our tangent
    # projection converges.
    case = linear_quadratic_case(30, random_state=2)
    V = QuadraticLyapunov.from_linearization(case.system)  # Q = I
    from roacert.ground_truth import pencil_max
    exact = pencil_max(case.system.M, V.P)
    reg = Region(case.system, V, 1.0, kind="boundary", transform=preconditioner(V, 30),
                 dtype=torch.float64, device="cpu")
    s = LangevinSampler(n_chains=128, random_state=0).sample(reg)
    assert abs(s.local_maxima.max() - exact) <= 1e-7 * abs(exact)


def test_unbounded_level_set_is_reported():
    class Flat:
        dim = 2

        def __call__(self, x):  # V < 1 on the x2 axis: {V <= 2} is unbounded
            return x[:, 0] ** 2 + x[:, 1] ** 2 / (1 + x[:, 1] ** 2)

    system = ODESystem(lambda x: -x, dim=2)
    reg = Region(system, Flat(), 2.0, dtype=torch.float64, device="cpu")
    u = torch.tensor([[0.0, 1.0]], dtype=torch.float64)
    with pytest.raises(UnboundedLevelSetError):
        reg.radial_crossing(u)


def test_retract_and_project():
    case = linear_quadratic_case(4, random_state=5)
    reg = whitened_region(case, "boundary", rho=1.5)
    g = torch.Generator().manual_seed(0)
    y = uniform_starts(reg, 16, g) * 1.3
    yr = reg.retract(y)
    np.testing.assert_allclose(case.V(reg.to_x(yr)).numpy(), 1.5, rtol=1e-10)
    q, grad, v, nrm = reg.evaluate(yr)
    d = reg.project(torch.randn(16, 4, generator=g, dtype=torch.float64), v, nrm)
    np.testing.assert_allclose((d * nrm).sum(dim=1).numpy(), 0.0, atol=1e-12)


@pytest.mark.parametrize("structure, cubic", [("auto", False), ("auto", True), ("none", False)])
def test_region_at_level_equals_a_fresh_region_and_shares_its_forms(structure, cubic):
    case = separable_cubic_case(6, random_state=0) if cubic else \
        linear_quadratic_case(6, random_state=0)
    T = preconditioner(case.V, 6)
    base = Region(case.system, case.V, 1.0, transform=T, structure=structure)
    rho = 0.37
    fresh = Region(case.system, case.V, rho, transform=T, structure=structure)
    level = base.at_level(rho)
    assert level.rho == rho and base.rho == 1.0 and level.path == fresh.path
    y = uniform_starts(fresh, 32, torch.Generator().manual_seed(0)) * 1.3
    for a, b in zip(level.retract_evaluate(y), fresh.retract_evaluate(y), strict=True):
        torch.testing.assert_close(a, b, rtol=0, atol=0)
    # the level's own state is its own: the seed values at its level, its reference
    q_base = base.seed_values()[1]
    torch.testing.assert_close(level.seed_values()[1], fresh.seed_values()[1], rtol=0, atol=0)
    if cubic:  # the cubic's decay ratio at the crossing depends on the level
        assert not torch.equal(level.seed_values()[1], q_base)
    assert level.reference().rho == rho and base.reference().rho == 1.0
    # the level-independent forms are shared, not recomputed: the whitening and the
    # evaluation path with its precomputed forms
    assert level.T is base.T and level._evaluation is base._evaluation


@pytest.mark.parametrize("rho", [0.0, -1.0, float("nan"), float("inf")])
def test_region_refuses_a_level_that_is_not_positive_and_finite(rho):
    from roacert.sampling import Region

    system = LinearSystem(-np.eye(2))
    V = QuadraticLyapunov(np.eye(2))
    with pytest.raises(ValueError, match="positive finite level"):
        Region(system, V, rho)
    with pytest.raises(ValueError, match="positive finite level"):
        Region(system, V, 1.0).at_level(rho)
    with pytest.raises(ValueError, match=r"finite \(2, 2\) matrix"):
        Region(system, V, 1.0, transform=np.eye(3))


def test_to_y_inverts_to_x():
    case = linear_quadratic_case(6, random_state=4)
    region = whitened_region(case)
    x = torch.randn(5, 6, dtype=torch.float64, generator=torch.Generator().manual_seed(0))
    torch.testing.assert_close(region.to_x(region.to_y(x)), x, rtol=1e-12, atol=1e-12)


def test_retraction_of_a_point_where_V_falls_along_its_ray_reaches_the_first_crossing():
    # V = |x|^2 / 2 + 3 exp(-((|x| - 1) / 0.3)^2) crosses the level 1 at r1 < 0.7 and
    # falls beyond its bump: from r = 1.5 (V = 1.31) the homogeneous guess lands at
    # r = 1.31 (V = 1.89), where dV/dr < 0 and Newton cannot move; the point must go
    # to the first crossing
    def bumped(r):
        return 0.5 * r * r + 3.0 * np.exp(-(((r - 1.0) / 0.3) ** 2))

    class Bumped:
        dim = 2

        def __call__(self, x):
            r = torch.linalg.vector_norm(x, dim=-1)
            return 0.5 * r * r + 3.0 * torch.exp(-(((r - 1.0) / 0.3) ** 2))

    V = Bumped()
    reg = Region(LinearSystem(-np.eye(2)), V, 1.0, kind="sublevel",
                 transform=torch.eye(2, dtype=torch.float64), structure="none")
    angles = torch.linspace(0.0, 2.0 * np.pi, 9, dtype=torch.float64)[:-1]
    y = 1.5 * torch.stack([torch.cos(angles), torch.sin(angles)], 1)
    yr = reg.retract(y)
    assert torch.all(V(reg.to_x(yr)) <= 1.0 + 1e-12)
    r_first = brentq(lambda r: bumped(r) - 1.0, 0.3, 0.7)
    np.testing.assert_allclose(torch.linalg.vector_norm(yr, dim=1).numpy(), r_first,
                               rtol=1e-10)
