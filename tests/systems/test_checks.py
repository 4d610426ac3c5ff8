"""Origin checks: Jacobians at the origin, equilibrium, Hurwitz and Schur checks."""

import numpy as np
import pytest
import torch

from roacert.exceptions import (
    NotAnEquilibriumError,
    NotLocallyStableError,
    SystemShapeError,
)
from roacert.lyapunov import (
    QuadraticLyapunov,
)
from roacert.systems import (
    LinearSystem,
    ODESystem,
    SeparableCubic,
    check_equilibrium,
    check_schur,
    jacobian_at_origin,
)
from roacert.systems._checks import check_hurwitz


@pytest.mark.parametrize("n, chunk", [(12, None), (12, 5), (300, None), (300, 64)])
def test_jacobian_of_separable_cubic_is_exact(n, chunk):
    system = SeparableCubic.random(n, random_state=0)
    exact = system.U @ np.diag(-system.a) @ system.U.T
    np.testing.assert_allclose(jacobian_at_origin(system, chunk=chunk), exact, atol=1e-13)


def test_check_schur_on_known_spectra():
    A = np.array([[0.5, 2.0], [0.0, -0.9]])  # triangular: eigenvalues 0.5 and -0.9
    np.testing.assert_allclose(np.sort(np.abs(check_schur(A))), [0.5, 0.9])
    rotation = 0.99 * np.array([[np.cos(1.0), -np.sin(1.0)], [np.sin(1.0), np.cos(1.0)]])
    assert np.abs(check_schur(rotation)).max() == pytest.approx(0.99)
    for bad in (np.diag([1.0, 0.5]), np.diag([-1.0, 0.5]), rotation / 0.99):
        with pytest.raises(NotLocallyStableError, match="not Schur"):
            check_schur(bad)
    with pytest.raises(NotLocallyStableError, match="not finite"):
        check_schur(np.diag([np.nan, 0.5]))
    with pytest.raises(SystemShapeError):
        check_schur(np.ones((2, 3)))


def test_lyapunov_inequality_proves_hurwitz_only_when_it_holds():
    from roacert.systems import check_hurwitz, lyapunov_proves_hurwitz

    system = LinearSystem.random_dense(40, random_state=3)
    M = np.asarray(system.M)
    P = QuadraticLyapunov.from_linearization(system).P
    assert lyapunov_proves_hurwitz(M, P)
    assert lyapunov_proves_hurwitz(M, 2.0 * P)  # the scale of P is irrelevant
    # no P proves an unstable matrix stable, and an indefinite P proves nothing
    assert not lyapunov_proves_hurwitz(-M, P)
    assert not lyapunov_proves_hurwitz(M, -P)
    # Hurwitz, but I is not a Lyapunov matrix of it (M + M^T is indefinite): no proof,
    # while the eigenvalues still say Hurwitz
    shear = np.array([[-0.1, 5.0], [0.0, -0.1]])
    assert not lyapunov_proves_hurwitz(shear, np.eye(2))
    check_hurwitz(shear)
    # a decay rate below the rounding margin is not taken as proved
    assert not lyapunov_proves_hurwitz(np.diag([-1e-17, -1.0]), np.eye(2))
    assert lyapunov_proves_hurwitz(np.diag([-1e-10, -1.0]), np.eye(2))
    assert not lyapunov_proves_hurwitz(np.diag([np.nan, -1.0]), np.eye(2))
    from roacert.exceptions import SystemShapeError
    with pytest.raises(SystemShapeError):
        lyapunov_proves_hurwitz(np.eye(3), np.eye(2))




@pytest.mark.parametrize("A", [np.diag([0.0, -1.0]), np.array([[0.0, 1.0], [-1.0, 0.0]])])
def test_check_hurwitz_refuses_an_eigenvalue_on_the_imaginary_axis(A):
    """Y04 (_checks.py:183, worst.real >= 0 -> > 0).

    A marginal linearization (an eigenvalue with real part exactly 0) is not
    locally exponentially stable: it must be refused like an unstable one.
    """

    assert np.max(np.linalg.eigvals(A).real) == 0.0
    with pytest.raises(NotLocallyStableError, match="not Hurwitz"):
        check_hurwitz(A)


def test_check_equilibrium_refuses_a_negative_offset():
    """Y05 (_checks.py:91, max |f_i(0)| -> max f_i(0)).

    f(0) = (-1e-3, 0) is not an equilibrium; the tolerance is on the magnitude.
    """
    system = ODESystem(lambda x: -x - torch.tensor([1e-3, 0.0], dtype=x.dtype), dim=2,
                       name="offset")
    with pytest.raises(NotAnEquilibriumError):
        check_equilibrium(system)
    with pytest.raises(NotAnEquilibriumError):
        QuadraticLyapunov.from_linearization(system)


def test_jacobian_of_a_linear_subclass_that_computes_something_else_is_autograds():
    class Flipped(LinearSystem):
        def __call__(self, x):
            return -super().__call__(x)

    M = np.diag([-1.0, -2.0])
    np.testing.assert_allclose(jacobian_at_origin(LinearSystem(M)), M)
    np.testing.assert_allclose(jacobian_at_origin(Flipped(M)), -M)  # was M: "stable"
    with pytest.raises(NotLocallyStableError):
        check_hurwitz(jacobian_at_origin(Flipped(M)))


def test_a_nan_jacobian_is_named_not_a_linalg_error():
    # -x + |x| x, with |x| written as a square root: autograd's derivative at 0 is NaN
    system = ODESystem(lambda x: -x + torch.sqrt((x ** 2).sum(1, keepdim=True)) * x, dim=2)
    with pytest.raises(NotLocallyStableError, match="not finite"):
        check_hurwitz(jacobian_at_origin(system))


def test_origin_checks_evaluate_on_the_device_given():
    # a system that refuses states off its device; "meta" stands in for a GPU here
    seen = []

    def f(x):
        seen.append(x.device.type)
        return -x

    system = ODESystem(f, dim=2)
    check_equilibrium(system, device="cpu")
    QuadraticLyapunov.from_linearization(system, device="cpu")
    assert set(seen) == {"cpu"}
    with pytest.raises((NotImplementedError, RuntimeError)):
        check_equilibrium(system, device="meta")  # reached the device: it was passed on
    assert seen[-1] == "meta"
