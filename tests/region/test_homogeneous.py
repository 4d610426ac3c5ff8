"""The core of candidates of local degree 1 (V ~ |C x|_1): degree, logarithmic norm, core."""

import numpy as np
import pytest
import torch

from roacert import LangevinSampler, ROACertifier
from roacert._problem import prepare_problem
from roacert._region._homogeneous import (
    estimated_degree,
    induced_norm,
    local_degree,
    log_norm,
    log_norm_upper_bound,
)
from roacert.lyapunov import NeuralLyapunov
from roacert.systems import InvertedPendulum, ODESystem
from roacert.systems._checks import jacobian_at_origin


def column_measure(B):
    """mu_1(B) = max_j (B_jj + sum_{i != j} |B_ij|)."""
    off = np.abs(B) - np.diag(np.abs(np.diag(B)))
    return float(np.max(np.diag(B) + off.sum(axis=0)))


class PolyhedralNorm:
    """V(x) = |C x|_1, declared of degree 1 with its local norm."""

    homogeneity_degree = 1

    def __init__(self, C):
        self.C = np.asarray(C, dtype=float)

    def __call__(self, x):
        return (x @ torch.as_tensor(self.C.T, dtype=x.dtype, device=x.device)).abs().sum(-1)

    def local_norm_matrix(self):
        return self.C


def linear(A):
    At = torch.as_tensor(np.asarray(A, dtype=float).T)
    return ODESystem(lambda x: x @ At.to(x.dtype), dim=At.shape[0])


C_SQUARE = np.array([[1.0, 0.3], [0.2, 1.0]])
A_STABLE = np.array([[-2.0, 1.0], [0.5, -2.0]])  # mu = -0.93085 for |C x|_1
A_GROWING = np.array([[-1.0, 2.0], [-0.5, -1.0]])  # Hurwitz, mu = +1.76064


@pytest.mark.parametrize("seed", range(4))
def test_log_norm_of_a_square_matrix_is_the_column_measure_of_the_similar_matrix(seed):
    rng = np.random.RandomState(seed)
    n = 1 + seed
    A, C = rng.standard_normal((n, n)), rng.standard_normal((n, n))
    truth = column_measure(C @ A @ np.linalg.inv(C))
    assert log_norm(A, C) == pytest.approx(truth, rel=1e-12, abs=1e-12)
    assert log_norm_upper_bound(A, C) == pytest.approx(truth, rel=1e-9, abs=1e-9)


@pytest.mark.parametrize("shape", [(2, 3), (3, 5)])
def test_log_norm_bounds_the_growth_rate_and_the_program_bounds_it(shape):
    n, m = shape
    rng = np.random.RandomState(m)
    A, C = rng.standard_normal((n, n)), rng.standard_normal((m, n))
    mu = log_norm(A, C)
    X = rng.standard_normal((20000, n))

    def norm(x):
        return np.abs(x @ C.T).sum(axis=1)

    h = 1e-7
    rates = (norm(X + h * X @ A.T) - norm(X)) / (h * norm(X))
    assert rates.max() <= mu + 1e-5
    assert rates.max() >= mu - 0.3 * abs(mu)  # reached near a vertex
    assert log_norm_upper_bound(A, C) >= mu - 1e-9
    ratio = norm(X @ A.T) / norm(X)
    assert ratio.max() <= induced_norm(A, C) + 1e-9


def test_induced_norm_of_a_square_matrix_is_the_column_sum_norm():
    A = np.array([[0.5, -0.2], [0.1, 0.3]])
    truth = np.abs(C_SQUARE @ A @ np.linalg.inv(C_SQUARE)).sum(axis=0).max()
    assert induced_norm(A, C_SQUARE) == pytest.approx(truth, rel=1e-12)


def test_degree_is_declared_or_estimated():
    assert estimated_degree(lambda x: x.abs().sum(1) + (x ** 2).sum(1), 3) == 1
    assert estimated_degree(lambda x: (x ** 2).sum(1) + x.abs().pow(3).sum(1), 3) == 2
    assert estimated_degree(lambda x: (x ** 2).sum(1) ** 2, 2) is None
    assert local_degree(PolyhedralNorm(np.eye(2)), 2) == 1


def test_the_core_rate_of_a_linear_system_is_the_log_norm():
    geometry = prepare_problem(linear(A_STABLE), PolyhedralNorm(C_SQUARE),
                               LangevinSampler(), "sublevel").geometry
    truth = column_measure(C_SQUARE @ A_STABLE @ np.linalg.inv(C_SQUARE))
    assert geometry.core_rate == pytest.approx(truth, rel=1e-12)
    assert geometry.degree == 1


def test_a_positive_log_norm_rejects_by_a_core_counterexample():
    res = ROACertifier(sampler=LangevinSampler(n_chains=80), random_state=0).certify_level(
        linear(A_GROWING), PolyhedralNorm(C_SQUARE), 1.0)
    truth = column_measure(C_SQUARE @ A_GROWING @ np.linalg.inv(C_SQUARE))
    assert res.status == "rejected" and "top direction" in res.reason
    assert res.evidence["core_rate"] == pytest.approx(truth, rel=1e-12)
    assert res.max_observed >= 0.5 * truth


def test_a_negative_log_norm_certifies_at_the_log_norm():
    # Vdot / V is constant along rays: its supremum on every level is mu exactly
    cert = ROACertifier(sampler=LangevinSampler(n_chains=80, n_steps=40, n_polish_steps=40),
                        random_state=0)
    res = cert.certify_level(linear(A_STABLE), PolyhedralNorm(C_SQUARE), 1.0)
    truth = column_measure(C_SQUARE @ A_STABLE @ np.linalg.inv(C_SQUARE))
    assert res.status == "certified"
    assert res.upper_bound >= truth and res.upper_bound < 0
    assert res.max_observed <= truth + 1e-12


def test_a_plain_degree_one_callable_is_refused_with_the_hook_named():
    V = PolyhedralNorm(C_SQUARE)
    cert = ROACertifier(sampler=LangevinSampler(n_chains=80, n_steps=10, n_polish_steps=10),
                        random_state=0)
    with pytest.warns(RuntimeWarning, match="local_norm_matrix"):
        cert.fit(linear(A_STABLE), lambda x: V(x))
    assert cert.certified_rho_ == 0.0


def test_a_wrong_local_norm_is_refused():
    V = PolyhedralNorm(C_SQUARE)
    V.local_norm_matrix = lambda: 2.0 * C_SQUARE
    with pytest.raises(ValueError, match="does not describe V"):
        prepare_problem(linear(A_STABLE), V, LangevinSampler(), "sublevel")


def test_an_l1_neural_candidate_has_the_stacked_local_norm():
    V = NeuralLyapunov(dim=3, norm="l1", hidden_sizes=(5,), n_outputs=2, random_state=1)
    C = V.local_norm_matrix()
    assert C.shape == (5, 3) and V.homogeneity_degree == 1
    x = torch.as_tensor(np.random.RandomState(0).standard_normal((4, 3)))
    t = 1e-6
    np.testing.assert_allclose(V(t * x).detach().numpy() / t,
                               np.abs(x.numpy() @ C.T).sum(1), rtol=1e-5)
    assert NeuralLyapunov(dim=2).homogeneity_degree == 2
    assert not hasattr(NeuralLyapunov(dim=2), "local_norm_matrix")


def pendulum_l1_candidate():
    """An l1 NeuralLyapunov whose first layer holds the left eigenvectors of the loop."""
    system = InvertedPendulum().closed_loop()
    A = jacobian_at_origin(system)
    S = np.linalg.eig(A.T)[1].T.real  # S A = diag(eigenvalues) S
    V = NeuralLyapunov(dim=2, norm="l1", hidden_sizes=(4,), n_outputs=2, random_state=0)
    with torch.no_grad():
        V.phi[0].weight.zero_()
        V.phi[0].weight[:2] = torch.as_tensor(S)
        V.phi[0].bias.zero_()
        V.phi[2].weight.zero_()
        V.phi[2].weight[0, 0] = V.phi[2].weight[1, 1] = 1.0
        V.phi[2].bias.zero_()
        V.R.mul_(0.05)
    return system, V, A


def test_an_l1_neural_candidate_has_the_log_norm_as_its_core():
    system, V, A = pendulum_l1_candidate()
    geometry = prepare_problem(system, V, LangevinSampler(), "sublevel").geometry
    assert geometry.core_rate == pytest.approx(log_norm(A, V.local_norm_matrix()))
    assert -3.0 < geometry.core_rate < -2.9  # ~ the slow eigenvalue, -2.962


@pytest.mark.slow
def test_an_l1_neural_candidate_is_certified_and_validated():
    from roacert import BisectionSearch
    from roacert.validation import validate_certificate

    system, V, _ = pendulum_l1_candidate()
    cert = ROACertifier(sampler=LangevinSampler(n_chains=128, n_steps=100, n_polish_steps=60),
                        search=BisectionSearch(rtol=0.1), confirm=False, random_state=0)
    cert.fit(system, V)
    assert cert.certified_rho_ > 0.05
    report = validate_certificate(cert, system, V, n_simulate=200, n_starts=8,
                                  random_state=0)
    assert report.passed, report


def test_an_inconclusive_level_of_an_undeclared_degree_one_candidate_names_the_hook():
    V = PolyhedralNorm(C_SQUARE)
    cert = ROACertifier(sampler=LangevinSampler(n_chains=80, n_steps=10, n_polish_steps=10),
                        random_state=0)
    with pytest.warns(RuntimeWarning, match="no level can be certified"):
        res = cert.certify_level(linear(A_STABLE), lambda x: V(x), 1.0)
    assert res.status == "inconclusive" and "local_norm_matrix" in res.reason


def test_the_program_is_an_upper_bound_strict_for_some_non_square_norms():
    # C A = H C with mu_1(H) <= beta is sufficient for |C x|_1 to decay at rate
    # beta, necessary for a square C only: for m > n the program's value can exceed
    # the logarithmic norm (which sampling approaches, above)
    gaps = []
    for seed in range(30):
        rng = np.random.RandomState(seed)
        A, C = rng.standard_normal((4, 4)), rng.standard_normal((7, 4))
        mu, bound = log_norm(A, C), log_norm_upper_bound(A, C)
        assert bound >= mu - 1e-9
        gaps.append((bound - mu) / abs(mu))
    assert max(gaps) > 0.05


def linear_map(A):
    from roacert.systems import DiscreteSystem

    At = torch.as_tensor(np.asarray(A, dtype=float).T)
    return DiscreteSystem(lambda x: x @ At.to(x.dtype), dim=At.shape[0])


@pytest.mark.parametrize("scale", [0.5, 1.5])
def test_the_core_rate_of_a_linear_map_is_the_induced_norm_minus_one(scale):
    # F(x) = A x with V = |C x|_1: (V(F(x)) - V(x)) / V(x) = n(A u) / n(u) - 1 on
    # every ray, whose supremum is ||C A C^{-1}||_1 - 1 (the largest column sum)
    A = scale * np.array([[0.5, 0.4], [-0.3, 0.6]])  # Schur for both scales
    truth = np.abs(C_SQUARE @ A @ np.linalg.inv(C_SQUARE)).sum(axis=0).max() - 1.0
    cert = ROACertifier(sampler=LangevinSampler(n_chains=80, n_steps=30, n_polish_steps=30),
                        random_state=0)
    res = cert.certify_level(linear_map(A), PolyhedralNorm(C_SQUARE), 1.0)
    if truth < 0:
        assert res.status == "certified" and res.tail["core_rate"] == pytest.approx(truth)
        assert res.upper_bound >= truth
    else:
        assert res.status == "rejected" and "top direction" in res.reason
        assert res.evidence["core_rate"] == pytest.approx(truth, rel=1e-12)
