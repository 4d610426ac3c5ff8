"""Checks of a problem before any level: refusals, the linearization and its stability proof."""

import numpy as np
import pytest
from fast_settings import fast_certifier

from roacert import (
    ROACertifier,
)
from roacert.exceptions import NotAnEquilibriumError, SystemShapeError
from roacert.lyapunov import (
    QuadraticLyapunov,
)
from roacert.systems import LinearSystem, ODESystem


def test_bad_problems_raise_clear_errors():
    V = QuadraticLyapunov(np.eye(2))
    with pytest.raises(SystemShapeError):
        fast_certifier().fit(object(), V)
    shifted = ODESystem(lambda x: -(x - 1.0), dim=2)
    with pytest.raises(NotAnEquilibriumError):
        fast_certifier().fit(shifted, V)
    wrong_shape = ODESystem(lambda x: -x[:, :1], dim=2)
    with pytest.raises(SystemShapeError):
        fast_certifier().fit(wrong_shape, V)
    with pytest.raises(ValueError):
        ROACertifier(confidence=1.5).fit(ODESystem(lambda x: -x, dim=2), V)


def test_unstable_system_is_refused_with_a_reason():
    # dx/dt = +x: the origin is unstable, there is no region of attraction to certify.
    from roacert.exceptions import NotLocallyStableError

    system = ODESystem(lambda x: x, dim=2)
    V = QuadraticLyapunov(np.eye(2))
    with pytest.raises(NotLocallyStableError, match="not Hurwitz"):
        fast_certifier(random_state=0).fit(system, V)


@pytest.mark.parametrize("shear, proved", [(0.5, True), (5.0, False)])
def test_certifier_takes_eigenvalues_only_when_V_does_not_prove_stability(
        monkeypatch, shear, proved):
    # V = |x|^2 proves M Hurwitz iff M + M^T < 0: true for a small shear, false for a
    # large one (M stays Hurwitz); the eigenvalue check runs exactly in the second case
    import roacert._problem as problem_module
    from roacert import BisectionSearch, LangevinSampler, ROACertifier

    calls = []
    real = problem_module.check_hurwitz

    def counting(A):
        calls.append(A.shape)
        return real(A)

    monkeypatch.setattr(problem_module, "check_hurwitz", counting)
    system = LinearSystem(np.array([[-1.0, shear], [0.0, -1.0]]))
    cert = ROACertifier(sampler=LangevinSampler(n_chains=80, n_steps=20, n_polish_steps=20),
                        search=BisectionSearch(rho_low=0.5, rho_high=1.0, max_iter=1),
                        confirm=False, random_state=0)
    cert.fit(system, QuadraticLyapunov(np.eye(2)))
    assert len(calls) == (0 if proved else 1)
