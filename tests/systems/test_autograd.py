"""Batched autograd Jacobians and the errors for numpy code or lost autograd."""

import numpy as np
import pytest
import torch

from roacert.exceptions import SystemShapeError
from roacert.lyapunov import QuadraticLyapunov, hessian_at_origin
from roacert.systems import ODESystem, check_equilibrium, jacobian_at_origin


def test_batched_and_rowwise_jacobians_agree_for_a_plain_callable():
    n = 50
    W = torch.randn(n, n, dtype=torch.float64, generator=torch.Generator().manual_seed(2))
    system = ODESystem(lambda x: -x + torch.tanh(x @ W) - x ** 3, dim=n)
    exact = -np.eye(n) + W.numpy().T
    for chunk in (None, 1, 8, n):
        np.testing.assert_allclose(jacobian_at_origin(system, chunk=chunk), exact, atol=1e-13)


def test_numpy_systems_get_a_named_cause_and_fix():
    def numpy_f(x):
        return -np.asarray(x)

    system = ODESystem(numpy_f, dim=2)
    with pytest.raises(SystemShapeError, match="torch operations"):
        check_equilibrium(system)
    with pytest.raises(SystemShapeError, match="torch operations"):
        QuadraticLyapunov.from_linearization(system)  # was AttributeError: no 'detach'
    with pytest.raises(SystemShapeError, match="numpy"):
        jacobian_at_origin(ODESystem(lambda x: torch.as_tensor(np.sin(x)), dim=2))


def test_autograd_lost_in_torch_tensor_is_named_not_an_eigenvalue_zero():
    def wrapped(x):
        return torch.tensor(-np.tanh(x.detach().numpy()), dtype=x.dtype)

    system = ODESystem(wrapped, dim=2)
    check_equilibrium(system)  # f(0) = 0 holds
    with pytest.raises(SystemShapeError, match="does not depend on its input through autograd"):
        jacobian_at_origin(system)
    with pytest.raises(SystemShapeError, match="autograd"):
        QuadraticLyapunov.from_linearization(system)
    with pytest.raises(SystemShapeError, match="autograd"):
        hessian_at_origin(lambda x: torch.tensor((x.detach().numpy() ** 2).sum(1)), 2)
    with pytest.raises(SystemShapeError, match="returned 4 values"):
        jacobian_at_origin(ODESystem(lambda x: torch.cat((x, x), 1), dim=2))
