"""Discrete-time systems, their discretizations and the Schur checks."""

import math

import numpy as np
import pytest
import scipy.linalg
import torch

from roacert.lyapunov import QuadraticLyapunov
from roacert.systems import (
    DiscreteSystem,
    LinearSystem,
    ODESystem,
    discretize,
    jacobian_at_origin,
    lyapunov_proves_schur,
)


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


def test_a_map_overriding_call_is_differentiated_not_trusted():
    class Doubled(DiscreteSystem):
        def __call__(self, x):
            return 2.0 * super().__call__(x)

    base = LinearSystem(0.3 * np.eye(2))
    assert Doubled(base, dim=2).linear_part() is None
    np.testing.assert_allclose(jacobian_at_origin(Doubled(base, dim=2)), 0.6 * np.eye(2))
    np.testing.assert_allclose(DiscreteSystem(base, dim=2).linear_part(), 0.3 * np.eye(2))
