"""PolynomialLyapunov: values, Lie derivatives and the linear terms."""

import numpy as np
import pytest
import torch

from roacert.exceptions import (
    NotPositiveDefiniteError,
)
from roacert.lyapunov import (
    PolynomialLyapunov,
    lie_derivative,
)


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


def test_polynomial_linear_terms_are_summed_per_variable_like_constants():
    from roacert.exceptions import NotPositiveDefiniteError

    # x1 - x1 + x1^2 + x2^2 = |x|^2: rows with the same exponent add up when V is
    # evaluated, so they are checked summed
    V = PolynomialLyapunov([[1, 0], [1, 0], [2, 0], [0, 2]], [1.0, -1.0, 1.0, 1.0])
    x = torch.tensor([[0.3, -0.4]], dtype=torch.float64)
    assert float(V(x)) == pytest.approx(0.25)
    with pytest.raises(NotPositiveDefiniteError, match="linear"):
        PolynomialLyapunov([[1, 0], [0, 1], [2, 0], [0, 2]], [1.0, -1.0, 1.0, 1.0])
