"""Systems and Lyapunov candidates."""

import numpy as np
import pytest
import torch

from roacert.exceptions import (
    NotAnEquilibriumError,
    NotLocallyStableError,
    NotPositiveDefiniteError,
)
from roacert.lyapunov import (
    DictGramLyapunov,
    PolynomialLyapunov,
    QuadraticLyapunov,
    lie_derivative,
)
from roacert.lyapunov._exact2d import exact_level_2d
from roacert.systems import LinearSystem, ODESystem, jacobian_at_origin
from roacert.systems._checks import check_equilibrium, check_hurwitz


def test_vdp_reference_values(vdp, vdp_reference):
    assert abs(vdp.roa_area() - vdp_reference["true_roa_area"]) < 1e-4
    V = QuadraticLyapunov.from_linearization(vdp)
    rho, _ = exact_level_2d(vdp, V)
    assert abs(rho - vdp_reference["quadratic_from_linearisation"]["rho_star"]) < 1e-5
    assert vdp.in_roa(np.zeros((1, 2)))[0] and not vdp.in_roa(np.array([[3.0, 3.0]]))[0]


def test_vdp_is_reversed_oscillator(vdp):
    x = torch.tensor([[0.3, -0.2]], dtype=torch.float64)
    fx = vdp(x)[0].numpy()
    np.testing.assert_allclose(fx, [0.2, 0.3 + (0.09 - 1) * -0.2])
    np.testing.assert_allclose(jacobian_at_origin(vdp), [[0, -1], [1, -1]], atol=1e-12)


def test_random_dense_is_hurwitz_and_non_normal():
    M = LinearSystem.random_dense(30, random_state=0).M
    assert np.linalg.eigvals(M).real.max() < 0
    assert np.linalg.norm(M @ M.T - M.T @ M) > 0.1 * np.linalg.norm(M) ** 2 / 30
    M2 = LinearSystem.random_dense(30, random_state=0).M
    np.testing.assert_array_equal(M, M2)


def test_quadratic_from_linearization_solves_lyapunov():
    sysm = LinearSystem.random_dense(6, random_state=1)
    Q = np.diag(np.arange(1.0, 7.0))
    P = QuadraticLyapunov.from_linearization(sysm, Q=Q).P
    np.testing.assert_allclose(sysm.M.T @ P + P @ sysm.M, -Q, atol=1e-10)
    with pytest.raises(NotLocallyStableError):
        QuadraticLyapunov.from_linearization(ODESystem(lambda x: x, dim=2))
    with pytest.raises(NotPositiveDefiniteError):
        QuadraticLyapunov(np.diag([1.0, -1.0]))


def test_polynomial_matches_numpy_and_lie_derivative_autograd(vdp, vdp_reference):
    terms = vdp_reference["candidates"][0]["V_terms"]
    V = PolynomialLyapunov.from_terms(terms, dim=2)
    x = torch.randn(7, 2, dtype=torch.float64, generator=torch.Generator().manual_seed(0))
    ref = sum(c * x[:, 0] ** int(k.split(",")[0]) * x[:, 1] ** int(k.split(",")[1])
              for k, c in terms.items())
    np.testing.assert_allclose(V(x).numpy(), ref.numpy(), rtol=1e-12)
    v, vdot = lie_derivative(vdp, V, x)
    # finite-difference check of Vdot = d/dt V(x(t))
    h = 1e-6
    vdot_fd = (V(x + h * vdp(x)) - V(x - h * vdp(x))) / (2 * h)
    np.testing.assert_allclose(vdot.numpy(), vdot_fd.numpy(), rtol=1e-6, atol=1e-9)
    with pytest.raises(NotPositiveDefiniteError):
        PolynomialLyapunov(np.array([[1, 0]]), np.array([1.0]))


def test_dictgram_is_pd_and_trains(vdp):
    V = DictGramLyapunov(n_iter=200, random_state=0).fit(vdp)
    assert np.linalg.eigvalsh(V.Q_).min() > 0
    assert V.loss_curve_[-1] < V.loss_curve_[0]
    V2 = DictGramLyapunov(n_iter=200, random_state=0).fit(vdp)
    np.testing.assert_array_equal(V.Q_, V2.Q_)
    rho, area = exact_level_2d(vdp, V)
    assert rho > 0 and area > 0.3 * vdp.roa_area()


def test_lyapunov_inequality_proves_hurwitz_only_when_it_holds():
    from roacert.systems import check_hurwitz, lyapunov_proves_hurwitz

    system = LinearSystem.random_dense(40, random_state=3)
    M = np.asarray(system.M)
    P = QuadraticLyapunov.from_linearization(system).P
    assert lyapunov_proves_hurwitz(M, P)
    assert lyapunov_proves_hurwitz(M, 2.0 * P)  # the scale of P is irrelevant
    # no P proves an unstable matrix stable, and an indefinite P proves nothing
    assert not lyapunov_proves_hurwitz(-M, P)
    assert not lyapunov_proves_hurwitz(M, -P)
    # Hurwitz, but I is not a Lyapunov matrix of it (M + M^T is indefinite): no proof,
    # while the eigenvalues still say Hurwitz
    shear = np.array([[-0.1, 5.0], [0.0, -0.1]])
    assert not lyapunov_proves_hurwitz(shear, np.eye(2))
    check_hurwitz(shear)
    # a decay rate below the rounding margin is not taken as proved
    assert not lyapunov_proves_hurwitz(np.diag([-1e-17, -1.0]), np.eye(2))
    assert lyapunov_proves_hurwitz(np.diag([-1e-10, -1.0]), np.eye(2))
    assert not lyapunov_proves_hurwitz(np.diag([np.nan, -1.0]), np.eye(2))
    from roacert.exceptions import SystemShapeError
    with pytest.raises(SystemShapeError):
        lyapunov_proves_hurwitz(np.eye(3), np.eye(2))


@pytest.mark.parametrize("shear, proved", [(0.5, True), (5.0, False)])
def test_certifier_takes_eigenvalues_only_when_V_does_not_prove_stability(
        monkeypatch, shear, proved):
    # V = |x|^2 proves M Hurwitz iff M + M^T < 0: true for a small shear, false for a
    # large one (M stays Hurwitz); the eigenvalue check runs exactly in the second case
    import roacert._problem as problem_module
    from roacert import BisectionSearch, LangevinSampler, ROACertifier

    calls = []
    real = problem_module.check_hurwitz

    def counting(A):
        calls.append(A.shape)
        return real(A)

    monkeypatch.setattr(problem_module, "check_hurwitz", counting)
    system = LinearSystem(np.array([[-1.0, shear], [0.0, -1.0]]))
    cert = ROACertifier(sampler=LangevinSampler(n_chains=80, n_steps=20, n_polish_steps=20),
                        search=BisectionSearch(rho_low=0.5, rho_high=1.0, max_iter=1),
                        confirm=False, random_state=0)
    cert.fit(system, QuadraticLyapunov(np.eye(2)))
    assert len(calls) == (0 if proved else 1)




@pytest.mark.parametrize("A", [np.diag([0.0, -1.0]), np.array([[0.0, 1.0], [-1.0, 0.0]])])
def test_check_hurwitz_refuses_an_eigenvalue_on_the_imaginary_axis(A):
    """Y04 (_checks.py:183, worst.real >= 0 -> > 0).

    A marginal linearization (an eigenvalue with real part exactly 0) is not
    locally exponentially stable: it must be refused like an unstable one.
    """
    assert np.max(np.linalg.eigvals(A).real) == 0.0
    with pytest.raises(NotLocallyStableError, match="not Hurwitz"):
        check_hurwitz(A)


def test_check_equilibrium_refuses_a_negative_offset():
    """Y05 (_checks.py:91, max |f_i(0)| -> max f_i(0)).

    f(0) = (-1e-3, 0) is not an equilibrium; the tolerance is on the magnitude.
    """
    system = ODESystem(lambda x: -x - torch.tensor([1e-3, 0.0], dtype=x.dtype), dim=2,
                       name="offset")
    with pytest.raises(NotAnEquilibriumError):
        check_equilibrium(system)
    with pytest.raises(NotAnEquilibriumError):
        QuadraticLyapunov.from_linearization(system)


def test_polynomial_linear_terms_are_summed_per_variable_like_constants():
    from roacert.exceptions import NotPositiveDefiniteError

    # x1 - x1 + x1^2 + x2^2 = |x|^2: rows with the same exponent add up when V is
    # evaluated, so they are checked summed
    V = PolynomialLyapunov([[1, 0], [1, 0], [2, 0], [0, 2]], [1.0, -1.0, 1.0, 1.0])
    x = torch.tensor([[0.3, -0.4]], dtype=torch.float64)
    assert float(V(x)) == pytest.approx(0.25)
    with pytest.raises(NotPositiveDefiniteError, match="linear"):
        PolynomialLyapunov([[1, 0], [0, 1], [2, 0], [0, 2]], [1.0, -1.0, 1.0, 1.0])


def test_exact_level_2d_refuses_non_finite_values():
    from roacert.exceptions import NonFiniteValueError

    # f overflows to inf beyond |x| ~ 2, where Vdot is NaN or inf: no decrease is read
    system = ODESystem(lambda x: -x * torch.exp(x.pow(2).sum(1, keepdim=True) * 200), dim=2)
    with pytest.raises(NonFiniteValueError, match="not finite"):
        exact_level_2d(system, QuadraticLyapunov(np.eye(2)), r_max=3.0, n_r=50, n_theta=20)


def test_jacobian_of_a_linear_subclass_that_computes_something_else_is_autograds():
    class Flipped(LinearSystem):
        def __call__(self, x):
            return -super().__call__(x)

    M = np.diag([-1.0, -2.0])
    np.testing.assert_allclose(jacobian_at_origin(LinearSystem(M)), M)
    np.testing.assert_allclose(jacobian_at_origin(Flipped(M)), -M)  # was M: "stable"
    with pytest.raises(NotLocallyStableError):
        check_hurwitz(jacobian_at_origin(Flipped(M)))


def test_a_nan_jacobian_is_named_not_a_linalg_error():
    # -x + |x| x, with |x| written as a square root: autograd's derivative at 0 is NaN
    system = ODESystem(lambda x: -x + torch.sqrt((x ** 2).sum(1, keepdim=True)) * x, dim=2)
    with pytest.raises(NotLocallyStableError, match="not finite"):
        check_hurwitz(jacobian_at_origin(system))


@pytest.mark.parametrize("a, b", [([np.nan, 1.0], [1.0, 1.0]), ([1.0, 1.0], [np.inf, 1.0]),
                                  ([np.inf, 1.0], [1.0, 1.0])])
def test_separable_cubic_refuses_non_finite_rates(a, b):
    from roacert.systems import SeparableCubic

    with pytest.raises(ValueError, match="finite"):
        SeparableCubic(a, b)


def test_origin_checks_evaluate_on_the_device_given():
    # a system that refuses states off its device; "meta" stands in for a GPU here
    seen = []

    def f(x):
        seen.append(x.device.type)
        return -x

    system = ODESystem(f, dim=2)
    check_equilibrium(system, device="cpu")
    QuadraticLyapunov.from_linearization(system, device="cpu")
    assert set(seen) == {"cpu"}
    with pytest.raises((NotImplementedError, RuntimeError)):
        check_equilibrium(system, device="meta")  # reached the device: it was passed on
    assert seen[-1] == "meta"
