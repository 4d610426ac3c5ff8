"""DictGramLyapunov: level objective (area under a decrease penalty) and the paper's hinge."""

import pickle

import numpy as np
import pytest
import torch
from sklearn.utils._param_validation import InvalidParameterError

from roacert.lyapunov import (
    DictGramLyapunov,
    QuadraticLyapunov,
    exact_level_2d,
    lie_derivative,
)
from roacert.systems import LinearSystem

pytestmark = pytest.mark.usefixtures("one_torch_thread")


def test_level_objective_keeps_the_linearization_quadratic(vdp):
    V = DictGramLyapunov(degree=2, n_iter=100, n_samples=2000, random_state=0).fit(vdp)
    P = QuadraticLyapunov.from_linearization(vdp).P
    np.testing.assert_allclose(V.hessian_at_origin(), 2 * P, rtol=1e-12)
    assert np.linalg.eigvalsh(V.Q_).min() > 0
    # Vdot < 0 close to the origin in every direction.
    t = np.linspace(0, 2 * np.pi, 64, endpoint=False)
    x = torch.as_tensor(1e-3 * np.stack((np.cos(t), np.sin(t)), axis=1))
    _, vdot = lie_derivative(vdp, V, x)
    assert bool((vdot < 0).all())
    assert np.isfinite(V.level_) and V.level_ > 0
    assert 0 < V.level_area_share_ <= 1


def test_level_objective_is_reproducible(vdp):
    kw = dict(degree=2, n_iter=50, n_samples=1000, random_state=3)
    V1 = DictGramLyapunov(**kw).fit(vdp)
    V2 = DictGramLyapunov(**kw).fit(vdp)
    np.testing.assert_array_equal(V1.Q_, V2.Q_)
    assert V1.loss_curve_ == V2.loss_curve_


def test_level_objective_beats_hinge_on_van_der_pol(vdp):
    kw = dict(degree=3, n_iter=400, n_samples=3000, random_state=0)
    level = DictGramLyapunov(objective="level", **kw).fit(vdp)
    hinge = DictGramLyapunov(objective="hinge", **kw).fit(vdp)
    area_level = exact_level_2d(vdp, level, n_r=400, n_theta=400)[1]
    area_hinge = exact_level_2d(vdp, hinge, n_r=400, n_theta=400)[1]
    assert area_level > area_hinge
    assert area_level / vdp.roa_area() > 0.6


@pytest.mark.slow
def test_level_objective_reaches_80_percent_of_the_true_roa(vdp):
    # The settings of benchmarks/vdp_tightness.py.
    V = DictGramLyapunov(objective="level", degree=3, n_iter=3000, n_samples=10000,
                         random_state=0).fit(vdp)
    _, area = exact_level_2d(vdp, V)
    assert area / vdp.roa_area() >= 0.8


def test_hinge_default_margin_is_the_papers(vdp):
    a = DictGramLyapunov(objective="hinge", n_iter=30, random_state=0).fit(vdp)
    b = DictGramLyapunov(objective="hinge", eps=0.1, n_iter=30, random_state=0).fit(vdp)
    np.testing.assert_array_equal(a.Q_, b.Q_)
    assert np.isnan(a.level_)


def test_objective_is_validated(vdp):
    with pytest.raises(InvalidParameterError):
        DictGramLyapunov(objective="area").fit(vdp)


def test_sample_radius_is_used_and_degree_one_works():
    system = LinearSystem.random_dense(3, random_state=0)
    V = DictGramLyapunov(degree=1, n_iter=20, n_samples=500, sample_radius=2.0,
                         random_state=0).fit(system)
    assert V.sample_radius_ == 2.0
    np.testing.assert_allclose(V.Q_, QuadraticLyapunov.from_linearization(system).P,
                               rtol=1e-9)


def test_evaluation_keeps_the_fingerprint_and_the_monomials():
    from roacert import fingerprint
    from roacert.lyapunov._dictgram import _degree_blocks, _monomial_tree, _monomials

    V = DictGramLyapunov(degree=4, n_iter=20, n_samples=500, random_state=0).fit(
        LinearSystem(-np.eye(3)))
    before = fingerprint(V)
    x = torch.randn(5, 3, dtype=torch.float64, generator=torch.Generator().manual_seed(0))
    V(x)
    assert fingerprint(V) == before  # the cached index tensors are not hashed
    # the host-side degree blocks give the dictionary the block search gives
    _, parent, last = _monomial_tree(3, 4)
    assert _degree_blocks(parent, 3) == [6, 10, 15]  # C(3+k-1, k) monomials of degree k
    z = _monomials(x, torch.as_tensor(parent), torch.as_tensor(last))
    exps = _monomial_tree(3, 4)[0]
    ref = torch.stack([torch.prod(x ** torch.as_tensor(e), dim=1) for e in exps], dim=1)
    torch.testing.assert_close(z, ref, rtol=1e-12, atol=0)


def test_gram_matrix_edits_reach_every_reader(vdp):
    D = DictGramLyapunov(degree=2, n_iter=5, n_samples=256, random_state=0).fit(vdp)
    x = torch.tensor([[0.3, -0.2]], dtype=torch.float64)
    v0, h0 = float(D(x)), D.hessian_at_origin()
    # an edit in place would leave V(x) on the cached copy: it is refused
    with pytest.raises(ValueError, match="read-only"):
        D.Q_ *= 2
    # a new array, of the same shape, is what V, its Hessian and pickles use from now on
    D.Q_ = D.Q_ * 2
    assert float(D(x)) == pytest.approx(2 * v0)
    np.testing.assert_allclose(D.hessian_at_origin(), 2 * h0)
    D2 = pickle.loads(pickle.dumps(D))
    assert float(D2(x)) == pytest.approx(2 * v0)
    with pytest.raises(ValueError, match="read-only"):  # a pickle too
        D2.Q_ *= 2


def test_dictgram_is_pd_and_trains(vdp):
    V = DictGramLyapunov(n_iter=200, random_state=0).fit(vdp)
    assert np.linalg.eigvalsh(V.Q_).min() > 0
    assert V.loss_curve_[-1] < V.loss_curve_[0]
    V2 = DictGramLyapunov(n_iter=200, random_state=0).fit(vdp)
    np.testing.assert_array_equal(V.Q_, V2.Q_)
    rho, area = exact_level_2d(vdp, V)
    assert rho > 0 and area > 0.3 * vdp.roa_area()
