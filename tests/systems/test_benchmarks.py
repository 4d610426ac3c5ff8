"""Benchmark plants: rest at the origin, LQR stabilises them, textbook equations."""

import numpy as np
import pytest
import torch

from roacert.systems import (
    CartPole,
    InvertedPendulum,
    PathTracking,
    Quadrotor2D,
    Quadrotor3D,
    TwoMachinePower,
    check_equilibrium,
    check_hurwitz,
    check_schur,
    is_discrete,
    jacobian_at_origin,
)

PLANTS = [InvertedPendulum(), PathTracking(), Quadrotor2D(), CartPole(), Quadrotor3D()]


@pytest.mark.parametrize("plant", PLANTS, ids=lambda p: type(p).__name__)
def test_benchmark_plants_rest_at_the_origin_and_lqr_stabilises_them(plant):
    x0 = torch.zeros(1, plant.dim, dtype=torch.float64)
    u_eq = torch.as_tensor(np.array(plant.u_equilibrium)).reshape(1, -1)
    assert u_eq.shape == (1, plant.n_inputs)
    np.testing.assert_allclose(plant.plant(x0, u_eq).numpy(), 0.0, atol=1e-12)
    assert np.all(plant.u_min < plant.u_equilibrium) and np.all(plant.u_equilibrium < plant.u_max)
    loop = plant.closed_loop()
    check_equilibrium(loop)  # f(0) = 0 after saturation
    A, B = plant.linearization()
    K = plant.lqr_gain()
    np.testing.assert_allclose(jacobian_at_origin(loop), A - B @ K, atol=1e-10)
    check_hurwitz(A - B @ K)
    # far from the origin the input is saturated
    x = torch.full((1, plant.dim), 5.0, dtype=torch.float64)
    u = loop.applied_input(x).numpy()
    assert np.all(u >= plant.u_min - 1e-12) and np.all(u <= plant.u_max + 1e-12)
    step = plant.closed_loop(dt=0.01, method="rk4")
    assert is_discrete(step)
    check_equilibrium(step)
    check_schur(jacobian_at_origin(step))


def test_pendulum_and_path_tracking_equations():
    p = InvertedPendulum()
    x = torch.tensor([[0.3, -0.2]], dtype=torch.float64)
    u = torch.tensor([[1.5]], dtype=torch.float64)
    ml2 = 0.15 * 0.25
    np.testing.assert_allclose(p.plant(x, u).numpy(),
                               [[-0.2, 9.81 / 0.5 * np.sin(0.3) + 0.1 * 0.2 / ml2 + 1.5 / ml2]])
    t = PathTracking()
    np.testing.assert_allclose(
        t.plant(x, u).numpy(),
        [[2 * np.sin(-0.2), 2 * 1.5 / 1.0 - np.cos(-0.2) / (10 / 2 - np.sin(-0.2))]])
    np.testing.assert_allclose(t.u_equilibrium, [0.1])


def test_quadrotor3d_hovers_and_its_linearization_is_the_textbook_one():
    q = Quadrotor3D()
    A, B = q.linearization()
    g, m = 9.81, 0.468
    np.testing.assert_allclose(A[0:3, 6:9], np.eye(3))
    np.testing.assert_allclose(A[3:6, 9:12], np.eye(3))
    # small roll tilts the thrust to -y, small pitch to +x
    np.testing.assert_allclose(A[6:9, 3:6], [[0, g, 0], [-g, 0, 0], [0, 0, 0]], atol=1e-12)
    np.testing.assert_allclose(B[8], np.full(4, 1 / m))
    assert np.abs(A[9:12]).max() == 0.0


def test_two_machine_power_system():
    s = TwoMachinePower()
    check_equilibrium(s)
    A = jacobian_at_origin(s)
    np.testing.assert_allclose(A, [[0, 1], [-np.cos(np.pi / 3), -0.5]], atol=1e-15)
    check_hurwitz(A)
    assert s.closed_loop() is s
    # the saddle at x1 = pi/3: an equilibrium that bounds the region of attraction
    x = torch.tensor([[np.pi / 3, 0.0]], dtype=torch.float64)
    np.testing.assert_allclose(s(x).numpy(), 0.0, atol=1e-15)
