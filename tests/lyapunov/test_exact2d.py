"""Exact two-dimensional levels: refusal of non-finite values."""

import numpy as np
import pytest
import torch

from roacert.lyapunov import (
    QuadraticLyapunov,
)
from roacert.lyapunov._exact2d import exact_level_2d
from roacert.systems import ODESystem


def test_exact_level_2d_refuses_non_finite_values():
    from roacert.exceptions import NonFiniteValueError

    # f overflows to inf beyond |x| ~ 2, where Vdot is NaN or inf: no decrease is read
    system = ODESystem(lambda x: -x * torch.exp(x.pow(2).sum(1, keepdim=True) * 200), dim=2)
    with pytest.raises(NonFiniteValueError, match="not finite"):
        exact_level_2d(system, QuadraticLyapunov(np.eye(2)), r_max=3.0, n_r=50, n_theta=20)
