"""Jacobians and Hessians at the origin by batched autograd, and the errors for numpy code."""

import numpy as np
import pytest
import torch

from roacert.exceptions import SystemShapeError
from roacert.lyapunov import QuadraticLyapunov, hessian_at_origin
from roacert.systems import ODESystem, SeparableCubic, check_equilibrium, jacobian_at_origin


@pytest.mark.parametrize("chunk", [None, 1, 7, 300])
def test_hessian_of_quadratics_is_exact(chunk):
    n = 300  # above the 256 dimensions where the sampler's own fallback stops
    np.testing.assert_array_equal(hessian_at_origin(lambda x: (x ** 2).sum(-1), n, chunk=chunk),
                                  2.0 * np.eye(n))
    rng = np.random.default_rng(0)
    L = rng.standard_normal((n, n))
    P = L @ L.T / n + np.eye(n)
    Pt = torch.as_tensor(P)
    H = hessian_at_origin(lambda x: ((x @ Pt) * x).sum(-1), n, chunk=chunk)
    np.testing.assert_allclose(H, 2.0 * P, atol=1e-12)


def test_hessian_of_a_dense_quartic_and_the_closed_form_hook():
    n = 40
    W = torch.randn(n, n, dtype=torch.float64, generator=torch.Generator().manual_seed(1))

    def V(x):  # the quartic term has no second-order part at 0
        return (x ** 2).sum(-1) + 0.1 * ((x @ W) ** 4).sum(-1) + (x[:, :1] * x[:, 1:2]).sum(-1)

    expected = 2.0 * np.eye(n)
    expected[0, 1] = expected[1, 0] = 1.0
    np.testing.assert_allclose(hessian_at_origin(V, n, chunk=9), expected, atol=1e-14)
    Vq = QuadraticLyapunov(np.diag(np.arange(1.0, 4.0)))
    np.testing.assert_array_equal(hessian_at_origin(Vq, 3), Vq.hessian_at_origin())
    # linear near 0: the Hessian vanishes
    np.testing.assert_array_equal(hessian_at_origin(lambda x: x.sum(-1) ** 1, 3), np.zeros((3, 3)))


@pytest.mark.parametrize("n, chunk", [(12, None), (12, 5), (300, None), (300, 64)])
def test_jacobian_of_separable_cubic_is_exact(n, chunk):
    system = SeparableCubic.random(n, random_state=0)
    exact = system.U @ np.diag(-system.a) @ system.U.T
    np.testing.assert_allclose(jacobian_at_origin(system, chunk=chunk), exact, atol=1e-13)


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
