"""State constraints: contain and intersect domains against exact answers and simulation."""

import numpy as np
import pytest
import torch
from fast_settings import FAST_SAMPLER

from roacert import BisectionSearch, LangevinSampler, ROACertifier
from roacert._region import Domain, Region
from roacert.ground_truth import discrete_linear_quadratic_case
from roacert.lyapunov import QuadraticLyapunov

LO, HI = np.array([-1.0, -0.5]), np.array([1.0, 0.8])


def _fast(**kw):
    return ROACertifier(sampler=LangevinSampler(**FAST_SAMPLER), random_state=0, **kw)


def _contain_level(P, lo, hi):
    # the ellipsoid's extent along x_i is sqrt(rho (P^-1)_ii)
    d = np.diag(np.linalg.inv(P))
    return float(np.min(np.minimum(hi, -lo) ** 2 / d))


@pytest.fixture(scope="module")
def linear_map():
    return discrete_linear_quadratic_case(2, random_state=2)


def test_contain_level_is_exact_for_a_quadratic_and_a_box(linear_map):
    case = linear_map
    exact = _contain_level(case.V.P, LO, HI)
    cert = _fast(domain=(LO, HI))
    below = cert.certify_level(case.system, case.V, 0.99 * exact)
    assert below.status == "certified", below.reason
    above = cert.certify_level(case.system, case.V, 1.01 * exact)
    assert above.status == "rejected" and "outside the domain" in above.reason
    x = torch.as_tensor(above.counterexample)[None]
    assert float(case.V(x)[0]) <= 1.01 * exact
    assert not Domain.of((LO, HI), 2).contains(x)[0]


def test_contain_closed_form_and_rays_agree(linear_map):
    case = linear_map
    exact = _contain_level(case.V.P, LO, HI)
    domain = Domain.of((LO, HI), 2)
    gen = torch.Generator().manual_seed(0)
    for rho, outside in ((0.999 * exact, False), (1.001 * exact, True)):
        closed = Region(case.system, case.V, rho, domain=domain)
        rays = Region(case.system, case.V, rho, domain=domain, structure="none")
        rays.quadratic_form = lambda: None  # force the sampled-ray check
        for region in (closed, rays):
            assert (region.contain_counterexample(gen) is not None) == outside


# a fit and a sampled intersect level on the autograd path: 15 s and 25 s on two cores
@pytest.mark.slow
def test_predict_respects_the_box(linear_map):
    case = linear_map
    cert = _fast(domain=(LO, HI), domain_mode="intersect", confirm=False,
                 search=BisectionSearch(rho_low=1.0, rho_high=2.0, rtol=0.9))
    cert.fit(case.system, case.V)
    assert cert.certified_rho_ > 0
    X = np.array([[0.0, 0.79], [0.0, 0.81], [-0.99, 0.0], [-1.01, 0.0]])
    v = case.V(torch.as_tensor(X)).numpy()
    assert np.all(v <= cert.certified_rho_)  # inside the ellipsoid, the box decides
    np.testing.assert_array_equal(cert.predict(X), [True, False, True, False])


@pytest.mark.slow
def test_intersect_certifies_more_than_contain_and_the_set_is_invariant(linear_map):
    case = linear_map
    exact = _contain_level(case.V.P, LO, HI)
    rho = 4.0 * exact
    contain = _fast(domain=(LO, HI)).certify_level(case.system, case.V, rho)
    assert contain.status == "rejected"
    res = _fast(domain=(LO, HI), domain_mode="intersect").certify_level(
        case.system, case.V, rho)
    assert res.status == "certified", res.reason
    # simulation: states of box ∩ {V <= rho} stay in it and converge
    rng = np.random.RandomState(0)
    X = rng.uniform(LO, HI, size=(20000, 2))
    X = X[case.V(torch.as_tensor(X)).numpy() <= rho]
    assert len(X) > 1000
    x = torch.as_tensor(X)
    box = Domain.of((LO, HI), 2)
    with torch.no_grad():
        for _ in range(200):
            x = case.system(x)
            assert bool(box.contains(x).all()) and bool((case.V(x) <= rho).all())
    assert float(x.abs().max()) < 1e-6


class _LeavesTheStrip:
    """``0.9 R(60 deg) x``, expanding once ``|x_2| > 0.2`` (outside the box)."""

    time = "discrete"
    dim = 2

    def __call__(self, x):
        c, s = np.cos(np.pi / 3), np.sin(np.pi / 3)
        R = torch.tensor([[c, -s], [s, c]], dtype=x.dtype)
        grow = 0.9 + 10.0 * torch.relu(x[:, 1:2].abs() - 0.2) ** 2
        return grow * (x @ R.T)


def test_intersect_needs_the_successor_in_the_domain():
    F, V = _LeavesTheStrip(), QuadraticLyapunov(np.eye(2))
    box = ([-1.0, -0.2], [1.0, 0.2])
    # on the strip V(F(x)) = 0.81 V(x): the decrease alone holds on box ∩ {V <= 1}
    region = Region(F, V, 1.0, domain=Domain.of(box, 2), domain_mode="intersect")
    x = torch.tensor([[0.95, 0.0]], dtype=torch.float64)
    assert float(V(F(x))[0]) < float(V(x)[0])
    res = _fast(domain=box, domain_mode="intersect").certify_level(F, V, 1.0)
    assert res.status == "rejected", res.reason
    assert "F(x) outside the domain" in res.reason
    # the counterexample is exact: a state of the cut set whose successor leaves the box
    xc = torch.as_tensor(res.counterexample)[None]
    assert bool(Domain.of(box, 2).contains(xc)[0]) and float(V(xc)[0]) <= 1.0
    assert not bool(Domain.of(box, 2).contains(F(xc))[0])
    assert region.monitored_at(res.counterexample) >= 0
    # and the decrease alone would have certified a set from which orbits diverge
    with torch.no_grad():
        for _ in range(4):
            x = F(x)
    assert float(V(x)[0]) > 1e3


def test_domain_parameters_are_checked(linear_map):
    case = linear_map
    with pytest.raises(ValueError, match="origin"):
        _fast(domain=([0.1, 0.1], [1.0, 1.0])).fit(case.system, case.V)
    with pytest.raises(ValueError, match="g\\(0\\)"):
        _fast(domain=lambda x: (x * x).sum(dim=1) + 1.0).fit(case.system, case.V)


def test_callable_domain_contains_by_rays(linear_map):
    case = linear_map
    # the disc of radius 0.5: the ellipsoid's largest semi-axis must fit
    rho_max = 0.25 * float(np.linalg.eigvalsh(case.V.P)[0])
    cert = _fast(domain=lambda x: (x * x).sum(dim=1) - 0.25)
    assert cert.certify_level(case.system, case.V, 0.95 * rho_max).status == "certified"
    assert cert.certify_level(case.system, case.V, 1.2 * rho_max).status == "rejected"


def test_record_round_trip_keeps_the_box(linear_map):
    case = linear_map
    cert = _fast(domain=(LO.tolist(), HI.tolist()), confirm=False,
                 search=BisectionSearch(rho_low=0.01, rho_high=0.02, rtol=0.9))
    cert.fit(case.system, case.V)
    again = ROACertifier.from_record(cert.to_json())
    assert again.domain_mode == "contain"
    np.testing.assert_array_equal(np.asarray(again.domain), [LO, HI])
    again.set_params(sampler=LangevinSampler(**FAST_SAMPLER)).fit(case.system, case.V)
    assert again.certified_rho_ == cert.certified_rho_


def test_continuous_intersect_needs_inflow_on_the_faces():
    from roacert.systems import LinearSystem

    # a rotation with decay: V = |x|^2 decreases, but the flow crosses the strip's faces
    M = np.array([[-0.1, -1.0], [1.0, -0.1]])
    system, V = LinearSystem(M), QuadraticLyapunov(np.eye(2))
    res = _fast(domain=([-1.0, -0.2], [1.0, 0.2]), domain_mode="intersect").certify_level(
        system, V, 1.0)
    assert res.status == "rejected" and "face" in res.reason
    # a diagonal decay points into every face of the box: certified. The supremum,
    # -0.2, is the outward share -x_2 / |x| at the corners (+-0.98, +-0.2) of the
    # strip and the disc; the extension the chains climb must stay below it
    # elsewhere (near the origin, away from every face, it is at most -1)
    res = _fast(domain=([-1.0, -0.2], [1.0, 0.2]), domain_mode="intersect").certify_level(
        LinearSystem(-np.eye(2)), V, 1.0)
    assert res.status == "certified", res.reason
    assert -0.2 - 0.05 < res.max_observed <= -0.2 + 1e-12 <= res.upper_bound


# a rotation with decay inside the ellipse {x_1^2 + (x_2 / 0.5)^2 <= 1}: on its
# boundary, x = (cos t, 0.5 sin t), grad g . f = 2 (-0.1 + 0.15 sin 2t), positive
# for sin 2t > 2/3. V = |x|^2 = 0.25 + 0.75 cos^2 t there, so the faces inside
# {V <= rho} all have inflow exactly when rho < 0.25 + 0.75 sin^2(asin(2/3) / 2)
_ROT = np.array([[-0.1, -0.2], [0.2, -0.1]])
_ELLIPSE_LEVEL = 0.25 + 0.75 * np.sin(np.arcsin(2.0 / 3.0) / 2.0) ** 2  # 0.34549


def _ellipse(x):
    return x[:, 0] ** 2 + (x[:, 1] / 0.5) ** 2 - 1.0


def _largest_outward_share(rho, n=200001):
    t = np.linspace(0.0, 2.0 * np.pi, n)
    x = np.stack([np.cos(t), 0.5 * np.sin(t)], axis=1)
    f, normal = x @ _ROT.T, np.stack([2 * x[:, 0], 8 * x[:, 1]], axis=1)
    share = (normal * f).sum(1) / np.linalg.norm(normal, axis=1) / np.linalg.norm(f, axis=1)
    return float(share[(x ** 2).sum(1) <= rho].max())


def test_callable_intersect_domain_against_the_exact_level():
    from roacert.systems import LinearSystem

    system, V = LinearSystem(_ROT), QuadraticLyapunov(np.eye(2))
    cert = _fast(domain=_ellipse, domain_mode="intersect").set_params(
        sampler__n_steps=150)  # with 100 steps the bound at rho = 0.3 stays above 0
    # below the exact level: certified, with the supremum (the outward share at
    # the disc's crossing of the ellipse, -0.1054 at rho = 0.3) between the
    # chains' best value and the bound
    exact = _largest_outward_share(0.3)
    assert -0.11 < exact < -0.10
    res = cert.certify_level(system, V, 0.3)
    assert res.status == "certified", res.reason
    assert exact - 0.01 < res.max_observed <= exact + 1e-6 and res.upper_bound >= exact
    # the same level is not contained in the ellipse (contain's exact level is 0.25)
    assert _fast(domain=_ellipse).certify_level(system, V, 0.3).status == "rejected"
    # above it: rejected by an exact state of the face where the flow points out
    res = cert.certify_level(system, V, 1.1 * _ELLIPSE_LEVEL)
    assert res.status == "rejected" and "face of the domain" in res.reason
    x = torch.as_tensor(res.counterexample)[None].requires_grad_(True)
    g = _ellipse(x)
    (normal,) = torch.autograd.grad(g.sum(), x)
    assert -1e-9 <= float(g[0].detach()) <= 0
    assert float(V(x.detach())[0]) <= 1.1 * _ELLIPSE_LEVEL
    assert float((normal * system(x.detach())).sum()) >= 0


def test_callable_intersect_map_against_the_exact_supremum(linear_map):
    import scipy.linalg

    # F = A x in the disc |x| <= 0.5 with the ellipse {V <= rho} reaching beyond
    # it: the monitored quantity is the larger of the decrease ratio (its
    # supremum the pencil's top eigenvalue) and |A x|^2 - 0.25, whose supremum on
    # the cut set is (sigma_1^2 - 1) 0.25 at 0.5 v_1 (A's top right singular vector)
    case, r = linear_map, 0.5
    A, P = np.asarray(case.system.linear_part()), case.V.P
    _, sigma, vt = np.linalg.svd(A)
    rho = 4.0 * r * r * np.linalg.eigvalsh(P)[0]  # 4 times the level contained in the disc
    assert r * r * vt[0] @ P @ vt[0] <= rho
    exact = max(scipy.linalg.eigh(A.T @ P @ A - P, P, eigvals_only=True)[-1],
                (sigma[0] ** 2 - 1.0) * r * r)
    res = _fast(domain=lambda x: (x * x).sum(dim=1) - r * r,
                domain_mode="intersect").certify_level(case.system, case.V, rho)
    assert res.status == "certified", res.reason
    assert exact - 1e-6 < res.max_observed <= exact + 1e-12 <= res.upper_bound + 1e-12
    # and the cut set is invariant: sampled states stay in it and converge
    X = np.random.RandomState(0).uniform(-r, r, size=(20000, 2))
    X = X[((X ** 2).sum(1) <= r * r) & (case.V(torch.as_tensor(X)).numpy() <= rho)]
    x = torch.as_tensor(X)
    with torch.no_grad():
        for _ in range(100):
            x = case.system(x)
            assert bool(((x * x).sum(1) <= r * r).all()) and bool((case.V(x) <= rho).all())
    assert float(x.abs().max()) < 1e-6


def test_callable_intersect_needs_the_successor_in_the_domain():
    F, V = _LeavesTheStrip(), QuadraticLyapunov(np.eye(2))
    res = _fast(domain=lambda x: x[:, 1] ** 2 - 0.04, domain_mode="intersect").certify_level(
        F, V, 1.0)
    assert res.status == "rejected" and "F(x) outside the domain" in res.reason
    xc = torch.as_tensor(res.counterexample)[None]
    assert abs(float(xc[0, 1])) <= 0.2 and abs(float(F(xc)[0, 1])) > 0.2


def test_callable_domain_rays_and_retraction():
    disc = Domain.of(lambda x: (x * x).sum(dim=1) - 0.25, 2)
    u = torch.nn.functional.normalize(torch.randn(64, 2, dtype=torch.float64), dim=1)
    # the first exit of the disc of radius 0.5, and s_max where it comes first
    s, n_reentrant = disc.ray_exit(u, torch.full((64,), 2.0, dtype=torch.float64))
    np.testing.assert_allclose(s.numpy(), 0.5, rtol=1e-12)
    assert n_reentrant == 0 and bool(torch.all(s <= 0.5))
    s, _ = disc.ray_exit(u, torch.full((64,), 0.3, dtype=torch.float64))
    np.testing.assert_array_equal(s.numpy(), 0.3)
    # the retraction brings outside states onto the circle from inside, and keeps the rest
    x = torch.cat([3.0 * u[:32], 0.2 * u[32:]])
    t = disc.ray_scale(x)
    np.testing.assert_allclose(torch.linalg.vector_norm(x * t[:, None], dim=1)[:32].numpy(),
                               0.5, rtol=1e-12)
    assert bool(torch.all(disc.contains(x * t[:, None])))
    np.testing.assert_array_equal(t[32:].numpy(), 1.0)
    # a ring outside the domain, 0.26 < |x|^2 < 0.46, and the domain again beyond
    # it: the rays exit at sqrt(0.26) and re-enter, which is counted
    ring = Domain.of(lambda x: 0.01 - ((x * x).sum(dim=1) - 0.36) ** 2, 2)
    s, n_reentrant = ring.ray_exit(u, torch.full((64,), 1.0, dtype=torch.float64))
    np.testing.assert_allclose(s.numpy(), np.sqrt(0.26), rtol=1e-12)
    assert n_reentrant == 64


def test_predict_respects_a_callable_intersect_domain():
    from roacert.systems import LinearSystem

    cert = _fast(domain=_ellipse, domain_mode="intersect", confirm=False,
                 search=BisectionSearch(rho_low=0.28, rho_high=0.3, rtol=0.9))
    cert.fit(LinearSystem(_ROT), QuadraticLyapunov(np.eye(2)))
    assert cert.certified_rho_ >= 0.28
    # in the disc and the ellipse; in the disc, not the ellipse; in the ellipse, not the disc
    X = np.array([[0.0, 0.49], [0.0, 0.51], [0.0, -0.51], [0.52, 0.0], [0.6, 0.0]])
    np.testing.assert_array_equal(cert.predict(X), [True, False, False, True, False])
