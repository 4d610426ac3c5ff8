"""The limit of Vdot / V at the origin: an exact floor of the bound and an exact refutation."""

import numpy as np
import pytest
import scipy.linalg
import torch

from roacert import LangevinSampler, ROACertifier
from roacert._region import linearization_directions
from roacert.lyapunov import QuadraticLyapunov, lie_derivative
from roacert.systems import ODESystem

A = np.array([[-1.0, 2.0], [-2.0, -1.0]])
P = np.array([[2.0, 0.3], [0.3, 1.0]])
# a stabilising cubic: Vdot / V is largest at the origin, where it tends to the
# top eigenvalue of the pencil (A^T P + P A, P)
DAMPED = ODESystem(lambda x: x @ torch.as_tensor(A.T, dtype=x.dtype) - x ** 3, dim=2,
                   name="damped")
RATE = float(scipy.linalg.eigh(A.T @ P + P @ A, P, eigvals_only=True).max())


def test_linearization_values_are_the_pencil_eigenvalues():
    values, vecs = linearization_directions(A, 2 * P, return_values=True)
    np.testing.assert_allclose(values, scipy.linalg.eigh(A.T @ P + P @ A, P,
                                                          eigvals_only=True)[::-1])
    # the first direction (whitened by the identity here) attains the top value
    x = vecs[0]
    assert x @ (A.T @ P + P @ A) @ x / (x @ P @ x) == pytest.approx(values[0], rel=1e-12)


@pytest.mark.parametrize("rho", [0.1, 0.3, 1.0])
def test_the_bound_is_never_below_the_limit_at_the_origin(rho):
    # The chains approach the origin only down to the core {V < 1e-6 rho} and from
    # outside; their bound fell below the supremum (RATE, reached as x -> 0) in most
    # of these runs. The reported bound never does; a chains' bound below a value
    # the sampler observed still leaves the level inconclusive (the floor is a lower
    # bound of the supremum, no evidence for an upper one)
    cert = ROACertifier(sampler=LangevinSampler(n_chains=512), random_state=0)
    res = cert.certify_level(DAMPED, QuadraticLyapunov(P), rho)
    assert res.tail["core_rate"] == pytest.approx(RATE, rel=1e-12)
    assert res.upper_bound >= res.tail["core_rate"]
    assert res.upper_bound >= res.tail["upper_bound_chains"] == res.upper_bound_chains
    assert res.tail["core_floor"] == (res.tail["upper_bound_chains"] < RATE)
    below = res.tail["upper_bound_chains"] < res.max_observed
    assert res.status == ("inconclusive" if below else "certified"), res.reason
    if below:
        assert "lies below a value the sampler observed" in res.reason


def test_a_marginal_linear_part_has_no_negative_bound_and_no_false_refutation():
    # A = [[-1, 2], [0, -1]] with V = |x|^2: x^T (A + A^T) x = -2 (x1 - x2)^2, so the
    # limit of Vdot / V at the origin is 0 along x1 = x2, and Vdot = -2 (x1 - x2)^2 -
    # 2 sum x^4 < 0 away from the origin. Vdot / V has supremum 0 on every level: no
    # level has a negative bound; and the computed Vdot, a rounding of a cancelling
    # sum near the origin, must not be taken for a counterexample
    M = np.array([[-1.0, 2.0], [0.0, -1.0]])
    system = ODESystem(lambda x: x @ torch.as_tensor(M.T, dtype=x.dtype) - x ** 3, dim=2,
                       name="marginal")
    res = ROACertifier(sampler=LangevinSampler(n_chains=256), random_state=0).certify_level(
        system, QuadraticLyapunov(np.eye(2)), 1.0)
    assert abs(res.tail["core_rate"]) <= 1e-12
    assert res.status == "inconclusive" and res.counterexample is None
    assert res.upper_bound >= 0 and "not negative" in res.reason
    assert ("marginal linear part" in res.reason) == res.tail["core_floor"]


def test_a_positive_limit_at_the_origin_refutes_every_level_exactly():
    # A is Hurwitz but V = |x|^2 is not a Lyapunov function of it: Vdot > 0 near the
    # origin along the top direction, and the strong cubic hides it further out
    M = np.array([[-1.0, 10.0], [0.0, -1.0]])
    system = ODESystem(lambda x: x @ torch.as_tensor(M.T, dtype=x.dtype)
                       - 2000.0 * x * (x ** 2).sum(1, keepdim=True), dim=2, name="hidden")
    V = QuadraticLyapunov(np.eye(2))
    res = ROACertifier(random_state=0).certify_level(system, V, 4.0)
    assert res.status == "rejected"
    assert res.reason.startswith("counterexample along the linearization's top direction")
    x = torch.as_tensor(res.counterexample, dtype=torch.float64)[None]
    v, vdot = lie_derivative(system, V, x)
    assert 0 < float(v[0]) <= 4.0 and float(vdot[0]) >= 0
    assert res.max_observed == pytest.approx(float(vdot[0] / v[0]))
    cert = ROACertifier(random_state=0).fit(system, V)
    assert cert.certified_rho_ == 0.0
    assert (cert.history_.status == "rejected").all()


def test_the_boundary_formulation_has_no_core():
    res = ROACertifier(region="boundary", sampler=LangevinSampler(n_chains=256),
                       random_state=0).certify_level(DAMPED, QuadraticLyapunov(P), 0.3)
    assert np.isnan(res.tail["core_rate"]) and not res.tail["core_floor"]


def test_a_core_no_linearization_covers_is_not_certified():
    # A = -I, V = |x|^4 (Hessian 0 at the origin): the chains stay out of the core
    # {V < 1e-6 rho}, a ball of 3% of the level's radius, and a second equilibrium
    # sits in it at (0.02, 0); before, the level was certified (and a fit confirmed
    # 2^30, predict accepting the equilibrium)
    def f(x):
        g = ((x[:, :1] - 0.02) ** 2 + x[:, 1:] ** 2) / 0.0004
        return -x * g

    system = ODESystem(f, dim=2)

    def V(x):
        return (x ** 2).sum(1) ** 2

    cert = ROACertifier(sampler=LangevinSampler(n_chains=128, n_steps=60, n_polish_steps=60),
                        random_state=0)
    with pytest.warns(RuntimeWarning, match="no level can be certified"):
        res = cert.certify_level(system, V, 1.0)
    assert res.status == "inconclusive"
    assert "Hessian at the origin is not positive definite" in res.reason
    assert res.upper_bound < 0  # the chains' bound, outside the core, is negative
    assert np.isnan(res.tail["core_rate"])


def test_fit_does_not_search_when_no_level_can_be_certified():
    system = ODESystem(lambda x: -x, dim=2)
    cert = ROACertifier(sampler=LangevinSampler(n_chains=128, n_steps=30, n_polish_steps=30),
                        random_state=0)
    with pytest.warns(RuntimeWarning, match="no level can be certified"):
        cert.fit(system, lambda x: (x ** 2).sum(1) ** 2)
    assert cert.certified_rho_ == 0.0 and cert.results_ == []
    assert "not searched" in cert.stopped_reason_
    assert not cert.predict([[0.0, 0.0], [0.1, 0.0]]).any()
