"""Hessians of candidates at the origin by batched autograd."""

import numpy as np
import pytest
import torch

from roacert.lyapunov import QuadraticLyapunov, hessian_at_origin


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
