"""Discrete-time systems, their discretizations and the Schur checks."""

import math

import numpy as np
import pytest
import scipy.linalg
import torch

from roacert.exceptions import NotLocallyStableError, SystemShapeError
from roacert.lyapunov import QuadraticLyapunov
from roacert.systems import (
    DiscreteSystem,
    LinearSystem,
    ODESystem,
    SeparableCubic,
    VanDerPol,
    check_schur,
    discretize,
    is_discrete,
    jacobian_at_origin,
    lyapunov_proves_schur,
)


def test_time_attribute_marks_every_system():
    assert not is_discrete(VanDerPol())
    assert not is_discrete(LinearSystem(-np.eye(2)))
    assert not is_discrete(SeparableCubic([1.0], [1.0]))
    assert not is_discrete(ODESystem(lambda x: -x, dim=1))
    assert not is_discrete(lambda x: -x)  # a plain callable is a vector field
    assert is_discrete(DiscreteSystem(lambda x: 0.5 * x, dim=1))

    class Odd:
        time = "hybrid"

    with pytest.raises(ValueError, match="continuous"):
        is_discrete(Odd())


@pytest.mark.parametrize("method, order", [("euler", 1), ("rk4", 4)])
def test_step_of_a_linear_system_matches_the_exponential(method, order):
    M = np.array(LinearSystem.random_dense(6, random_state=2).M)
    dt = 0.05
    step = ODESystem(lambda x: x @ torch.as_tensor(M).T, dim=6).discretize(dt, method)
    x = torch.randn(5, 6, dtype=torch.float64, generator=torch.Generator().manual_seed(0))
    exact = x.numpy() @ scipy.linalg.expm(dt * M).T
    err = np.abs(step(x).numpy() - exact).max()
    scale = np.linalg.norm(dt * M, 2) ** (order + 1)
    assert err < 2.0 * scale * np.abs(x.numpy()).max() * np.sqrt(6)
    # the exact step matrix of a LinearSystem: Taylor polynomial of exp(dt M)
    A = discretize(LinearSystem(M), dt, method).linear_part()
    taylor = sum(np.linalg.matrix_power(dt * M, k) / math.factorial(k) for k in range(order + 1))
    np.testing.assert_allclose(A, taylor, atol=1e-14)
    np.testing.assert_allclose(jacobian_at_origin(step), A, atol=1e-13)


def test_discretize_refuses_bad_arguments():
    system = ODESystem(lambda x: -x, dim=2)
    with pytest.raises(ValueError, match="dt"):
        system.discretize(0.0)
    with pytest.raises(ValueError, match="method"):
        system.discretize(0.1, "midpoint")
    with pytest.raises(ValueError, match="already"):
        discretize(system.discretize(0.1), 0.1)


def test_check_schur_on_known_spectra():
    A = np.array([[0.5, 2.0], [0.0, -0.9]])  # triangular: eigenvalues 0.5 and -0.9
    np.testing.assert_allclose(np.sort(np.abs(check_schur(A))), [0.5, 0.9])
    rotation = 0.99 * np.array([[np.cos(1.0), -np.sin(1.0)], [np.sin(1.0), np.cos(1.0)]])
    assert np.abs(check_schur(rotation)).max() == pytest.approx(0.99)
    for bad in (np.diag([1.0, 0.5]), np.diag([-1.0, 0.5]), rotation / 0.99):
        with pytest.raises(NotLocallyStableError, match="not Schur"):
            check_schur(bad)
    with pytest.raises(NotLocallyStableError, match="not finite"):
        check_schur(np.diag([np.nan, 0.5]))
    with pytest.raises(SystemShapeError):
        check_schur(np.ones((2, 3)))


def test_discrete_lyapunov_equation_and_its_proof():
    system = discretize(LinearSystem.random_dense(30, random_state=4), 0.2, "rk4")
    A = system.linear_part()
    Q = np.diag(np.linspace(1.0, 3.0, 30))
    P = QuadraticLyapunov.from_linearization(system, Q=Q).P
    np.testing.assert_allclose(A.T @ P @ A - P, -Q, atol=1e-10)
    np.testing.assert_allclose(P, scipy.linalg.solve_discrete_lyapunov(A.T, Q), atol=1e-10)
    assert lyapunov_proves_schur(A, P)
    assert not lyapunov_proves_schur(A / 0.5, P)
    assert not lyapunov_proves_schur(A, -P)
    # the discrete equation is used for a map, the continuous one for the same matrix
    # as a vector field
    P_cont = QuadraticLyapunov.from_linearization(LinearSystem(A - np.eye(30))).P
    assert not np.allclose(P, P_cont)


def test_from_linearization_refuses_an_unstable_map():
    with pytest.raises(NotLocallyStableError, match="not Schur"):
        QuadraticLyapunov.from_linearization(DiscreteSystem(lambda x: 1.2 * x, dim=2))
    with pytest.raises(NotLocallyStableError, match="not Schur"):
        QuadraticLyapunov.from_linearization(DiscreteSystem(lambda x: -x, dim=2))


def test_a_map_overriding_call_is_differentiated_not_trusted():
    class Doubled(DiscreteSystem):
        def __call__(self, x):
            return 2.0 * super().__call__(x)

    base = LinearSystem(0.3 * np.eye(2))
    assert Doubled(base, dim=2).linear_part() is None
    np.testing.assert_allclose(jacobian_at_origin(Doubled(base, dim=2)), 0.6 * np.eye(2))
    np.testing.assert_allclose(DiscreteSystem(base, dim=2).linear_part(), 0.3 * np.eye(2))
