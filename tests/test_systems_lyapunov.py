"""Systems and Lyapunov candidates."""

import numpy as np
import pytest
import torch

from roacert.exceptions import NotLocallyStableError, NotPositiveDefiniteError
from roacert.lyapunov import (
    DictGramLyapunov,
    PolynomialLyapunov,
    QuadraticLyapunov,
    lie_derivative,
)
from roacert.lyapunov._exact2d import exact_level_2d
from roacert.systems import LinearSystem, ODESystem, jacobian_at_origin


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
