"""QuadraticLyapunov from the linearization, continuous and discrete time."""

import numpy as np
import pytest

from roacert.exceptions import (
    NotLocallyStableError,
    NotPositiveDefiniteError,
)
from roacert.lyapunov import (
    QuadraticLyapunov,
)
from roacert.systems import (
    DiscreteSystem,
    LinearSystem,
    ODESystem,
)


def test_from_linearization_refuses_an_unstable_map():
    with pytest.raises(NotLocallyStableError, match="not Schur"):
        QuadraticLyapunov.from_linearization(DiscreteSystem(lambda x: 1.2 * x, dim=2))
    with pytest.raises(NotLocallyStableError, match="not Schur"):
        QuadraticLyapunov.from_linearization(DiscreteSystem(lambda x: -x, dim=2))


def test_quadratic_from_linearization_solves_lyapunov():
    sysm = LinearSystem.random_dense(6, random_state=1)
    Q = np.diag(np.arange(1.0, 7.0))
    P = QuadraticLyapunov.from_linearization(sysm, Q=Q).P
    np.testing.assert_allclose(sysm.M.T @ P + P @ sysm.M, -Q, atol=1e-10)
    with pytest.raises(NotLocallyStableError):
        QuadraticLyapunov.from_linearization(ODESystem(lambda x: x, dim=2))
    with pytest.raises(NotPositiveDefiniteError):
        QuadraticLyapunov(np.diag([1.0, -1.0]))
