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
    with pytest.raises(ValueError, match="box domain"):
        _fast(domain=lambda x: (x * x).sum(dim=1) - 1.0,
              domain_mode="intersect").fit(case.system, case.V)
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
    # a diagonal decay points into every face of the box: no counterexample (the
    # supremum -0.2 sits at the box's corners, a kink the fast sampler's tail bound
    # does not resolve to a negative bound)
    res = _fast(domain=([-1.0, -0.2], [1.0, 0.2]), domain_mode="intersect").certify_level(
        LinearSystem(-np.eye(2)), V, 1.0)
    assert res.status != "rejected", res.reason
    assert res.max_observed < 0
