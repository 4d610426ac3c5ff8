"""VanDerPol: reference values and the reversed oscillator."""

import numpy as np
import torch

from roacert.lyapunov import (
    QuadraticLyapunov,
)
from roacert.lyapunov._exact2d import exact_level_2d
from roacert.systems import jacobian_at_origin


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
