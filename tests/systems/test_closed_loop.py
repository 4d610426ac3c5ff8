"""Closed loops, saturation, linearization of plants and LQR."""

import numpy as np
import pytest
import scipy.linalg
import torch

from roacert.systems import (
    ClosedLoop,
    InvertedPendulum,
    LinearFeedback,
    is_discrete,
    jacobian_at_origin,
    linearize_plant,
    lqr,
)


def _linear_plant(A, B):
    At, Bt = torch.as_tensor(A), torch.as_tensor(B)
    return lambda x, u: x @ At.T + u @ Bt.T


def test_linearize_plant_recovers_a_linear_plant():
    rng = np.random.default_rng(0)
    A, B = rng.standard_normal((4, 4)), rng.standard_normal((4, 2))
    A_hat, B_hat = linearize_plant(_linear_plant(A, B), 4, 2)
    np.testing.assert_allclose(A_hat, A, atol=1e-15)
    np.testing.assert_allclose(B_hat, B, atol=1e-15)


@pytest.mark.parametrize("time", ["continuous", "discrete"])
def test_lqr_solves_the_riccati_equation_and_stabilises(time):
    A = np.array([[1.0, 1.0], [0.0, 1.0]])  # unstable in both times
    B = np.array([[0.0], [1.0]])
    Q, R = np.eye(2), np.array([[2.0]])
    K = lqr(A, B, Q, R, time=time)
    Acl = A - B @ K
    if time == "continuous":
        S = scipy.linalg.solve_continuous_are(A, B, Q, R)
        np.testing.assert_allclose(K, np.linalg.solve(R, B.T @ S))
        assert np.linalg.eigvals(Acl).real.max() < 0
    else:
        S = scipy.linalg.solve_discrete_are(A, B, Q, R)
        np.testing.assert_allclose(A.T @ S @ A - S - A.T @ S @ B @ K + Q, 0, atol=1e-10)
        assert np.abs(np.linalg.eigvals(Acl)).max() < 1
    loop = ClosedLoop(_linear_plant(A, B), LinearFeedback(K), dim=2, time=time)
    assert is_discrete(loop) == (time == "discrete")
    np.testing.assert_allclose(jacobian_at_origin(loop), Acl, atol=1e-14)


def test_saturation_clamps_and_keeps_the_linearization_inside():
    plant = lambda x, u: u  # noqa: E731  dx/dt = u
    loop = ClosedLoop(plant, LinearFeedback([[1.0, 0.0], [0.0, 1.0]]), dim=2,
                      u_min=[-0.5, -1.0], u_max=[0.5, 2.0])
    x = torch.tensor([[3.0, -3.0], [0.1, 0.2], [-3.0, 3.0]], dtype=torch.float64)
    np.testing.assert_allclose(loop(x).numpy(), [[-0.5, 2.0], [-0.1, -0.2], [0.5, -1.0]])
    np.testing.assert_allclose(jacobian_at_origin(loop), -np.eye(2))
    with pytest.raises(ValueError, match="u_min"):
        ClosedLoop(plant, LinearFeedback([[1.0]]), dim=1, u_min=1.0, u_max=0.0)
    with pytest.raises(ValueError, match="time"):
        ClosedLoop(plant, LinearFeedback([[1.0]]), dim=1, time="hybrid")


def test_a_torch_module_controller():
    net = torch.nn.Linear(2, 1, bias=False, dtype=torch.float64)
    with torch.no_grad():
        net.weight.copy_(torch.tensor([[-2.0, -3.0]]))
    loop = ClosedLoop(InvertedPendulum().plant, net, dim=2, u_min=-6.0, u_max=6.0)
    A, B = InvertedPendulum().linearization()
    np.testing.assert_allclose(jacobian_at_origin(loop), A + B @ np.array([[-2.0, -3.0]]),
                               atol=1e-12)
