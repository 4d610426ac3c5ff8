"""NeuralLyapunov.fit: a trained candidate, reproducible, that certifies a large set."""

import numpy as np
import pytest
import torch

from roacert import BisectionSearch, LangevinSampler, ROACertifier
from roacert.lyapunov import NeuralLyapunov
from roacert.systems import VanDerPol

DOMAIN = [[-2.5, -3.3], [2.5, 3.3]]


def _tiny(seed=0):
    cert = ROACertifier(sampler=LangevinSampler(n_chains=80, n_steps=10, n_polish_steps=20),
                        search=BisectionSearch(rtol=0.3, max_iter=2), confirm=False)
    return NeuralLyapunov(dim=2, hidden_sizes=(8,), n_rounds=1, n_iter=10, n_samples=200,
                          n_collocation=100, t_end=10.0, dt=0.05, certifier=cert,
                          random_state=seed)


def test_fit_gives_a_positive_definite_candidate_with_history():
    V = _tiny().fit(VanDerPol(1.0), DOMAIN)
    assert list(V.history_["round"]) == [0]
    for col in ("loss", "fit", "outside", "zubov", "decrease", "certified_rho",
                "certified_share", "time_s"):
        assert np.isfinite(V.history_[col]).all()
    np.testing.assert_array_equal(V.domain_, np.asarray(DOMAIN))
    gen = torch.Generator().manual_seed(0)
    x = 3.0 * torch.randn(500, 2, generator=gen, dtype=torch.float64)
    with torch.no_grad():
        assert float(V(torch.zeros(1, 2, dtype=torch.float64))) == 0.0
        assert bool((V(x) > 0).all())
    assert np.all(np.linalg.eigvalsh(V.hessian_at_origin()) > 0)


def test_fit_is_reproducible_under_a_fixed_random_state(one_torch_thread):
    a, b = _tiny(3).fit(VanDerPol(1.0), DOMAIN), _tiny(3).fit(VanDerPol(1.0), DOMAIN)
    for pa, pb in zip(a.parameters(), b.parameters(), strict=True):
        assert torch.equal(pa, pb)
    assert a.history_["certified_rho"].tolist() == b.history_["certified_rho"].tolist()


def test_fit_checks_the_dimension_and_the_loss_weights():
    with pytest.raises(ValueError, match="dim"):
        NeuralLyapunov(dim=3).fit(VanDerPol(1.0))
    with pytest.raises(ValueError, match="4 values"):
        NeuralLyapunov(dim=2, loss_weights=(1.0, 1.0, 1.0)).fit(VanDerPol(1.0), DOMAIN)


def test_simulated_labels_count_a_state_that_leaves_the_box_as_outside():
    from roacert.lyapunov._zubov import simulate_cost

    X = torch.tensor([[1.0, 1.0], [0.1, 0.0], [3.0, 0.0]], dtype=torch.float64)
    conv, cost = simulate_cost(VanDerPol(1.0), X, t_end=30.0, dt=0.05, scale=3.0)
    assert conv.tolist() == [True, True, False] and torch.isinf(cost[2])
    # the first state's trajectory (inside the limit cycle) leaves [-1.1, 1.1]^2
    box = (torch.full((2,), -1.1, dtype=torch.float64), torch.full((2,), 1.1,
                                                                     dtype=torch.float64))
    conv, _ = simulate_cost(VanDerPol(1.0), X, t_end=30.0, dt=0.05, scale=3.0, box=box)
    assert conv.tolist() == [False, True, False]


def test_backward_labels_match_a_forward_simulation_of_their_states():
    # backward from states inside the limit cycle: every recorded state is in the
    # region, in the box and below the cost cap, and its cost to go matches a
    # forward simulation with a four times finer step (both RK4: the two differ by
    # the integration error, measured below 1e-3 relative; 1e-2 leaves room for
    # states near the cycle, where the forward time to converge is longest)
    from roacert.lyapunov._zubov import backward_samples, simulate_cost

    system = VanDerPol(1.0)
    low, high = (torch.as_tensor(d, dtype=torch.float64) for d in DOMAIN)
    gen = torch.Generator().manual_seed(0)
    X0 = 0.5 * (torch.rand(40, 2, generator=gen, dtype=torch.float64) - 0.5)
    conv0, cost0 = simulate_cost(system, X0, t_end=30.0, dt=0.02, scale=3.0)
    assert conv0.all()
    B, J = backward_samples(system, X0, cost0, 10.0, low, high, t_end=30.0, dt=0.02)
    assert len(B) > 200
    assert bool((J <= 10.0).all()) and bool(((B >= low) & (B <= high)).all())
    assert system.in_roa(B.numpy()).all()
    pick = torch.randperm(len(B), generator=gen)[:300]
    conv, J_fwd = simulate_cost(system, B[pick], t_end=60.0, dt=0.005, scale=3.0)
    assert conv.all()
    np.testing.assert_allclose(J[pick].numpy(), J_fwd.numpy(), rtol=1e-2)
    assert bool((J[pick] > cost0.max()).any())  # the backward runs add cost


def test_training_in_float32_keeps_float64_weights():
    V = _tiny()
    assert V.training_dtype == torch.float32
    V.fit(VanDerPol(1.0), DOMAIN)
    assert all(p.dtype == torch.float64 for p in V.parameters())
    W = _tiny().set_params(training_dtype=None).fit(VanDerPol(1.0), DOMAIN)
    assert all(p.dtype == torch.float64 for p in W.parameters())
    # the same start in another arithmetic ends at other weights
    assert not all(torch.equal(a, b) for a, b in zip(V.parameters(), W.parameters(),
                                                     strict=True))


@pytest.mark.slow
def test_trained_candidate_certifies_most_of_the_true_roa():
    system = VanDerPol(1.0)
    V = NeuralLyapunov(dim=2, random_state=0).fit(system)
    cert = ROACertifier(confidence=0.99, random_state=0).fit(system, V)
    xs, ys = np.linspace(-2.6, 2.6, 400), np.linspace(-3.3, 3.3, 400)
    grid = torch.as_tensor(np.stack(np.meshgrid(xs, ys), -1).reshape(-1, 2))
    inside = cert.predict(grid.numpy())
    area = inside.sum() * (xs[1] - xs[0]) * (ys[1] - ys[0])
    # 98.0% measured (benchmarks neural_roa, vdp1); 95.64% is the best published share
    assert area / system.roa_area() > 0.96
    assert system.in_roa(grid.numpy()[inside]).all()
