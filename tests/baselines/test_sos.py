"""SOS (cvxpy + Clarabel) and Drake baselines: polynomial forms, fixed-V levels, alternation."""

import numpy as np
import pytest
import torch

pytest.importorskip("cvxpy")
pytest.importorskip("clarabel")
from sklearn.utils._param_validation import InvalidParameterError  # noqa: E402

from roacert.baselines.sos import (  # noqa: E402
    SOSRegionOfAttraction,
    SOSSolverError,
    _peval,
    candidate_polynomial,
    lie_derivative_polynomial,
    sos_level,
    vector_field_polynomial,
)
from roacert.exceptions import NotLocallyStableError, SystemShapeError  # noqa: E402
from roacert.ground_truth import separable_cubic_case  # noqa: E402
from roacert.lyapunov import (  # noqa: E402
    DictGramLyapunov,
    PolynomialLyapunov,
    QuadraticLyapunov,
    exact_level_2d,
    lie_derivative,
)
from roacert.systems import LinearSystem, ODESystem, SeparableCubic, VanDerPol  # noqa: E402

pytestmark = pytest.mark.usefixtures("one_torch_thread")


# Grid-exact level of the linearization quadratic (vdp_reference.json).
RHO_QUAD = 2.304478


@pytest.mark.parametrize("system", [VanDerPol(0.7), LinearSystem.random_dense(4, random_state=1),
                                    SeparableCubic.random(3, random_state=2)])
def test_vector_field_polynomial_matches_system(system):
    X = np.random.default_rng(0).normal(size=(50, system.dim))
    f = vector_field_polynomial(system)
    got = np.stack([_peval(fi, X) for fi in f], axis=1)
    want = system(torch.as_tensor(X)).numpy()
    np.testing.assert_allclose(got, want, rtol=1e-10, atol=1e-12)


def test_candidate_and_lie_derivative_polynomials_match_autograd(vdp, vdp_reference):
    X = np.random.default_rng(1).normal(size=(40, 2))
    Xt = torch.as_tensor(X)
    cands = [QuadraticLyapunov.from_linearization(vdp),
             PolynomialLyapunov.from_terms(vdp_reference["candidates"][0]["V_terms"], dim=2),
             DictGramLyapunov(degree=2, n_iter=20, random_state=0).fit(vdp)]
    f = vector_field_polynomial(vdp)
    for V in cands:
        v = candidate_polynomial(V)
        val, vdot = lie_derivative(vdp, V, Xt)
        np.testing.assert_allclose(_peval(v, X), val.detach().numpy(), rtol=1e-10, atol=1e-12)
        np.testing.assert_allclose(_peval(lie_derivative_polynomial(v, f), X),
                                   vdot.detach().numpy(), rtol=1e-9, atol=1e-10)


def test_unknown_system_is_refused():
    with pytest.raises(SystemShapeError, match="polynomial"):
        vector_field_polynomial(ODESystem(lambda x: -x, dim=2))


def test_sos_level_vdp_quadratic_is_tight_and_not_above_exact(vdp):
    res = sos_level(vdp, QuadraticLyapunov.from_linearization(vdp))
    assert res.status == "optimal"
    # Sound: not above the grid-exact level; tight: within 1e-5 of it.
    assert res.rho <= RHO_QUAD
    assert res.rho >= RHO_QUAD * (1 - 1e-5)


def test_sos_level_separable_cubic_recovers_exact_level():
    case = separable_cubic_case(3, random_state=0)
    res = sos_level(case.system, case.V)
    assert res.rho <= case.rho_star * (1 + 1e-7)
    assert res.rho >= case.rho_star * (1 - 1e-4)


def test_sos_level_linear_reaches_the_cap():
    system = LinearSystem.random_dense(4, random_state=3)
    V = QuadraticLyapunov.from_linearization(system)
    res = sos_level(system, V, rho_max=1.0)
    assert res.rho == pytest.approx(1.0, abs=1e-6)


def test_sos_level_without_a_cap_on_a_linear_system_says_to_pass_one():
    system = LinearSystem.random_dense(3, random_state=3)
    V = QuadraticLyapunov.from_linearization(system)
    with pytest.raises(SOSSolverError, match="pass rho_max"):
        sos_level(system, V)


def test_odd_degrees_are_refused(vdp):
    V = QuadraticLyapunov.from_linearization(vdp)
    with pytest.raises(ValueError, match="lambda_degree must be an even"):
        sos_level(vdp, V, lambda_degree=1)
    with pytest.raises(ValueError, match="degree must be even"):
        SOSRegionOfAttraction(degree=3).fit(vdp)


def test_sos_level_needs_local_decrease(vdp):
    # For V = |x|^2, A^T + A = diag(0, -2): Vdot is not negative definite at 0.
    with pytest.raises(NotLocallyStableError):
        sos_level(vdp, QuadraticLyapunov(np.eye(2)))


def test_alternation_validates_parameters(vdp):
    with pytest.raises(InvalidParameterError):
        SOSRegionOfAttraction(degree=1).fit(vdp)


def test_alternation_degree6_reaches_85_percent_and_is_sound(vdp):
    est = SOSRegionOfAttraction(degree=6, n_points=600, random_state=0).fit(vdp)
    rho, area = exact_level_2d(vdp, est.V_, n_r=600, n_theta=600)
    # SOS level of the normalised candidate is ~1 and never above the grid-exact one.
    assert est.rho_ <= rho * (1 + 1e-4)
    assert est.rho_ == pytest.approx(1.0, abs=1e-3)
    assert area / vdp.roa_area() >= 0.85
    assert est.V_.degree == 6
    assert est.solve_time_ <= est.fit_time_


def test_drake_matches_own_sos_on_quadratic(vdp):
    import importlib.util

    from roacert.baselines.drake import drake_level

    if importlib.util.find_spec("pydrake") is None:
        pytest.skip("pydrake is not installed (pip install drake)")
    res = drake_level(vdp, QuadraticLyapunov.from_linearization(vdp), timeout=120)
    assert res["ok"], res["reason"]
    assert res["rho"] == pytest.approx(RHO_QUAD, rel=1e-5)


def test_alternation_init_degree_is_checked(vdp, vdp_reference):
    V6 = vdp_reference["candidates"][0]["V_terms"]
    with pytest.raises(ValueError, match="degree"):
        SOSRegionOfAttraction(degree=4, init=V6).fit(vdp)


# ------------------------------------------------- inputs the polynomial forms refuse
def test_a_constant_term_is_no_equilibrium_and_is_refused():
    from roacert.exceptions import NotAnEquilibriumError

    # Van der Pol shifted by f(0) = (0.3, 0): Vdot changes sign arbitrarily close to
    # the origin, yet the solver "certified" rho = 1.2 before this check
    f = [{(0, 1): -1.0, (0, 0): 0.3}, {(1, 0): 1.0, (0, 1): -1.0, (2, 1): 1.0}]
    with pytest.raises(NotAnEquilibriumError, match="component 0"):
        vector_field_polynomial(f)
    with pytest.raises(NotAnEquilibriumError):
        sos_level(f, {(2, 0): 1.0, (0, 2): 1.0}, rho_max=10.0)
    with pytest.raises(NotAnEquilibriumError):
        SOSRegionOfAttraction(degree=4, n_iter=1, n_points=50, random_state=0).fit(f)
    # an explicit zero constant is fine
    f[0][(0, 0)] = 0.0
    assert vector_field_polynomial(f)[0][(0, 0)] == 0.0


def test_a_subclass_that_computes_something_else_is_refused():
    class Saturated(LinearSystem):
        def __call__(self, x):
            return super().__call__(x) + x ** 3

    # its parameters describe -x, its field is -x + x^3: the closed form would
    # certify every level (rho_max = 100) where the exact one is 1
    with pytest.raises(SystemShapeError, match="overrides LinearSystem.__call__"):
        vector_field_polynomial(Saturated(-np.eye(2)))

    class Squared(QuadraticLyapunov):
        def __call__(self, x):
            return super().__call__(x) ** 2

    with pytest.raises(SystemShapeError, match="overrides QuadraticLyapunov.__call__"):
        candidate_polynomial(Squared(np.eye(2)))
    # a subclass that keeps the function is converted as its parent
    class Named(VanDerPol):
        label = "vdp"

    assert vector_field_polynomial(Named()) == vector_field_polynomial(VanDerPol())


def test_alternation_on_a_linear_system_says_why_it_cannot_run():
    with pytest.raises(ValueError, match="linear.*rho_max"):
        SOSRegionOfAttraction(degree=2, n_iter=1, n_points=50, random_state=0).fit(
            LinearSystem([[-1.0, 0.5], [0.0, -2.0]]))
