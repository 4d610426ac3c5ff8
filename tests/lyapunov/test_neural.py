"""NeuralLyapunov: positive definite by construction, clonable, picklable, movable."""

import pickle

import numpy as np
import pytest
import torch
from sklearn.base import clone

from roacert.lyapunov import NeuralLyapunov, hessian_at_origin


@pytest.mark.parametrize("norm", ["l2", "l1"])
@pytest.mark.parametrize("activation", ["tanh", "softplus", "leaky_relu"])
def test_zero_at_the_origin_and_positive_elsewhere(norm, activation):
    V = NeuralLyapunov(dim=3, hidden_sizes=(16, 8), n_outputs=2, activation=activation,
                       norm=norm, random_state=0)
    assert float(V(torch.zeros(1, 3, dtype=torch.float64)).detach()) == 0.0
    gen = torch.Generator().manual_seed(1)
    x = torch.randn(2000, 3, generator=gen, dtype=torch.float64)
    x = x * torch.logspace(-4, 1, 2000, dtype=torch.float64)[:, None]
    v = V(x).detach()
    r = x.norm(dim=1)
    bound = V.eps * (r ** 2 if norm == "l2" else r)  # V >= eps |x|^2 (l1: eps |x|)
    assert torch.all(v >= bound * (1 - 1e-12)) and torch.all(v > 0)


def test_hessian_at_origin_is_exact():
    V = NeuralLyapunov(dim=4, hidden_sizes=(12,), n_outputs=3, random_state=3)
    x0 = torch.zeros(4, dtype=torch.float64)
    J = torch.autograd.functional.jacobian(lambda z: V.phi(z[None])[0], x0).numpy()
    R = V.R.detach().numpy()
    expected = 2.0 * (J.T @ J + V.eps * np.eye(4) + R.T @ R)
    np.testing.assert_allclose(V.hessian_at_origin(), expected, atol=1e-13)
    np.testing.assert_allclose(hessian_at_origin(lambda x: V(x), 4), expected, atol=1e-13)
    L1 = NeuralLyapunov(dim=4, norm="l1", random_state=3)
    assert not hasattr(L1, "hessian_at_origin")


def test_clone_pickle_and_set_params():
    V = NeuralLyapunov(dim=2, hidden_sizes=(8, 8), eps=0.05, random_state=7)
    x = torch.randn(10, 2, dtype=torch.float64, generator=torch.Generator().manual_seed(0))
    W = clone(V)
    assert W.get_params() == V.get_params()
    assert torch.equal(W(x), V(x))  # an integer seed: the same initial weights
    with torch.no_grad():
        V.R.mul_(2.0)
    P = pickle.loads(pickle.dumps(V))
    assert torch.equal(P(x), V(x)) and not torch.equal(W(x), V(x))
    assert not torch.equal(NeuralLyapunov(dim=2, random_state=8)(x),
                           NeuralLyapunov(dim=2, random_state=7)(x))
    V.set_params(hidden_sizes=(4,))
    assert V.phi[0].out_features == 4
    with pytest.raises(ValueError):
        NeuralLyapunov(dim=2, norm="l3")
    with pytest.raises(ValueError):
        NeuralLyapunov(dim=2, eps=0.0)


def test_moves_with_to_and_follows_dtype():
    V = NeuralLyapunov(dim=2, random_state=0)
    assert V.R.dtype == torch.float64
    V32 = NeuralLyapunov(dim=2, random_state=0).to(torch.float32)
    x = torch.randn(5, 2, generator=torch.Generator().manual_seed(0))
    assert V32(x).dtype == torch.float32
    np.testing.assert_allclose(V32(x).detach().numpy(), V(x.double()).detach().numpy(),
                               rtol=1e-5)
    assert V.to("cpu") is V
