"""Bad problems end in a typed error or an honest non-certificate; work is never lost."""

import time

import numpy as np
import pytest
import torch
from fast_settings import FAST_SAMPLER

from roacert import (
    BisectionSearch,
    BlockMaxima,
    GEVTailEstimator,
    LangevinSampler,
    ROACertifier,
)
from roacert._level_test import look_sizes
from roacert._problem import check_problem
from roacert.exceptions import (
    NonFiniteValueError,
    NotAnEquilibriumError,
    NotLocallyStableError,
    NotPositiveDefiniteError,
    RoacertError,
    SystemShapeError,
)
from roacert.lyapunov import QuadraticLyapunov
from roacert.systems import ODESystem, VanDerPol


def _cert(**kw):
    return ROACertifier(sampler=LangevinSampler(**FAST_SAMPLER), search=BisectionSearch(rtol=0.05),
                        **kw)


STABLE = ODESystem(lambda x: -x + 0.1 * x ** 3, dim=2, name="stable")
V2 = QuadraticLyapunov(np.eye(2))


@pytest.mark.parametrize("system, V, error, match", [
    (ODESystem(lambda x: -x[:, :1], dim=2), V2, SystemShapeError, "shape"),
    (ODESystem(lambda x: (-x).numpy(), dim=2), V2, SystemShapeError, "torch tensor"),
    (STABLE, lambda x: (x ** 2).sum(1, keepdim=True), SystemShapeError, "shape"),
    (ODESystem(lambda x: -x + 1.0, dim=2), V2, NotAnEquilibriumError, "equilibrium"),
    (ODESystem(lambda x: x, dim=2), V2, NotLocallyStableError, "Hurwitz"),
    (ODESystem(lambda x: torch.stack([-x[:, 0], x[:, 0] * 0.0 + x[:, 1] ** 3], 1), dim=2), V2,
     NotLocallyStableError, "Hurwitz"),
    (STABLE, lambda x: (x ** 2).sum(1) + 1.0, NotPositiveDefiniteError, "vanish"),
    (STABLE, lambda x: x[:, 0] ** 2 - x[:, 1] ** 2, NotPositiveDefiniteError, "positive"),
    (STABLE, lambda x: (x ** 2).sum(1) / (x[:, 0] - 0.1), NonFiniteValueError, "V returned"),
    # errors inside the user's code name the callable and the batch it failed on
    (STABLE, lambda x: (x @ torch.eye(3)).sum(1), SystemShapeError,
     r"V failed on a \(1, 2\) torch.float64 batch: RuntimeError"),
    (ODESystem(lambda x: (-x).float(), dim=2), V2, SystemShapeError,
     "returned torch.float32 for a torch.float64 batch"),
    (ODESystem(lambda x: (-x + x ** 3).detach(), dim=2), V2, SystemShapeError,
     "does not depend on its input through autograd"),
])
def test_bad_problems_raise_typed_errors(system, V, error, match):
    with pytest.raises(error, match=match) as info:
        _cert(random_state=0).fit(system, V)
    assert isinstance(info.value, RoacertError)
    # the typed errors keep scikit-learn habits: ValueError / RuntimeError
    assert isinstance(info.value, (ValueError, RuntimeError))


@pytest.mark.parametrize("params", [
    dict(confidence=0.0), dict(confidence=1.0), dict(confidence=-0.5), dict(max_time=0),
    dict(max_time=-1.0), dict(region="inside"), dict(verbose=-1),
])
def test_invalid_parameters(params):
    with pytest.raises(ValueError):
        ROACertifier(**params).fit(STABLE, V2)


@pytest.mark.parametrize("step, params", [
    (LangevinSampler, dict(n_chains=0)), (LangevinSampler, dict(n_chains=10.5)),
    (LangevinSampler, dict(step_size=-1.0)), (BisectionSearch, dict(rtol=0.0)),
    (BisectionSearch, dict(rho_low=-1.0)), (BlockMaxima, dict(block_size=0)),
    (LangevinSampler, dict(n_jobs=0)),
])
def test_invalid_step_parameters(step, params):
    name = {LangevinSampler: "sampler", BisectionSearch: "search",
            BlockMaxima: "block_maxima"}[step]
    with pytest.raises(ValueError):
        ROACertifier(**{name: step(**params)}).fit(STABLE, V2)


def test_too_few_chains_for_the_tail_bound_are_refused_before_any_level():
    calls = []
    cert = ROACertifier(sampler=LangevinSampler(n_chains=79), random_state=0)
    with pytest.raises(ValueError, match="n_chains >= 80"):
        cert.fit(ODESystem(lambda x: calls.append(1) or -x, dim=2), V2)
    assert not calls  # refused before f was evaluated
    with pytest.raises(ValueError, match="gives 4 block maxima"):
        ROACertifier(sampler=LangevinSampler(n_chains=64), block_maxima=BlockMaxima(
            block_size=16)).certify_level(STABLE, V2, 0.5)


@pytest.mark.parametrize("params, match", [
    (dict(tail_estimator__method="profil"), "method"),
    (dict(tail_estimator__confidence="0.9"), "confidence"),
    (dict(block_maxima__block_size="8"), "block_size"),
    (dict(sampler__n_steps=-1), "n_steps"),
    (dict(sampler__device=3), "device"),
    (dict(sampler__device="nodev"), "device='nodev' cannot be used"),
    (dict(tail_estimator__k_order=1000), "k_order=1000 exceeds the 128 block maxima"),
])
def test_step_parameters_are_checked_before_the_problem_is_touched(params, match):
    # a typo in a step's parameter costs nothing: before, it surfaced after the
    # first level's sampling (seconds to minutes at large N), some as a TypeError
    calls = []
    cert = ROACertifier(random_state=0).set_params(**params)
    with pytest.raises(ValueError, match=match):
        cert.fit(ODESystem(lambda x: calls.append(1) or -x, dim=2), V2)
    assert not calls


def test_looks_keep_at_least_k_order_block_maxima():
    sampler = LangevinSampler(n_chains=4096)
    blocks = BlockMaxima(block_size=8)
    assert look_sizes(3, sampler, 10, blocks) == [256, 1024, 4096]
    # the first look's 32 block maxima are too few for k_order = 40: it is dropped
    assert look_sizes(3, sampler, 10, blocks, GEVTailEstimator(k_order=40)) == [1024, 4096]
    assert look_sizes(2, sampler, 10, blocks, GEVTailEstimator(k_order=200)) is None


def test_steps_without_the_parameters_the_certifier_sets_are_refused():
    class NoSeed(LangevinSampler):
        def get_params(self, deep=True):
            params = super().get_params(deep)
            params.pop("random_state")
            return params

    with pytest.raises(TypeError, match="has no parameter 'random_state'"):
        ROACertifier(sampler=NoSeed()).fit(STABLE, V2)

    class NotAnEstimator:
        def sample(self, region):
            pass

    with pytest.raises(ValueError, match="get_params"):
        ROACertifier(sampler=NotAnEstimator()).fit(STABLE, V2)


def test_a_failed_refit_leaves_no_certificate_of_the_previous_problem():
    cert = _cert(random_state=0).fit(STABLE, V2)
    assert cert.certified_rho_ > 0 and cert.predict([[0.5, 0.5]])[0]

    def broken(x):
        raise RuntimeError("boom")

    with pytest.raises(SystemShapeError, match="boom"):
        cert.fit(STABLE, broken)
    # before, certified_rho_ of V2 stayed and predict applied it to the new V
    for name in ("certified_rho_", "certificate_", "history_", "results_", "_V"):
        assert not hasattr(cert, name)
    from sklearn.exceptions import NotFittedError
    from sklearn.utils.validation import check_is_fitted
    with pytest.raises(NotFittedError):
        check_is_fitted(cert)
    with pytest.raises(NotFittedError):
        cert.predict([[0.5, 0.5]])


def test_block_size_larger_than_sample_is_refused():
    cert = ROACertifier(sampler=LangevinSampler(n_chains=64, n_steps=20, n_polish_steps=20),
                        block_maxima=BlockMaxima(block_size=128), random_state=0)
    with pytest.raises(ValueError, match="block"):
        cert.certify_level(STABLE, V2, 0.5)


def test_max_time_returns_best_level_so_far():
    vdp = VanDerPol()
    V = QuadraticLyapunov.from_linearization(vdp)
    t0 = time.perf_counter()
    cert = _cert(random_state=0, max_time=1e-3).fit(vdp, V)
    assert time.perf_counter() - t0 < 60
    # the budget was spent during the first level: that level is kept
    assert len(cert.history_) == 1
    assert "max_time" in cert.stopped_reason_ and not cert.confirmed_
    first = cert.results_[0]
    assert cert.certified_rho_ == (first.rho if first.certified else 0.0)
    full = _cert(random_state=0).fit(vdp, V)
    assert full.stopped_reason_ == "converged" and full.confirmed_
    assert cert.certified_rho_ <= full.certified_rho_


def test_keyboard_interrupt_keeps_history_and_reraises():
    vdp = VanDerPol()
    V = QuadraticLyapunov.from_linearization(vdp)
    calls = []

    class Interrupting(BisectionSearch):
        def run(self, certify):
            def wrapped(rho, stage):
                calls.append(rho)
                if len(calls) == 3:
                    raise KeyboardInterrupt
                return certify(rho, stage)
            return super().run(wrapped)

    cert = _cert(random_state=0).set_params(search=Interrupting(rtol=0.05))
    with pytest.raises(KeyboardInterrupt):
        cert.fit(vdp, V)
    assert len(cert.history_) == 2
    assert list(cert.history_.rho) == calls[:2]
    assert not hasattr(cert, "certified_rho_")


def test_nan_inside_the_region_is_reported():
    # f is NaN on a ring inside the level set: the level is not certified, and its
    # reason names the typed error and a state on the ring
    def f(x):
        r2 = (x ** 2).sum(1, keepdim=True)
        bad = (r2 > 0.2) & (r2 < 0.3)
        return torch.where(bad, torch.full_like(x, float("nan")), -x)

    system = ODESystem(f, dim=2)
    res = _cert(random_state=0).certify_level(system, V2, 0.5)
    assert res.status == "inconclusive" and res.upper_bound == np.inf
    assert res.reason.startswith("NonFiniteValueError") and res.evidence["error"]
    x = np.array([float(v) for v in res.reason.split("x = [")[1].split("]")[0].split()])
    assert 0.2 <= x @ x <= 0.3
    # the level below the ring is certified
    assert _cert(random_state=0).certify_level(system, V2, 0.19).certified


def test_levels_past_a_non_finite_f_or_an_unbounded_set_fail_and_the_fit_goes_on():
    # f is NaN where |x|^2 > 2.5 (the true answer is 2.5 for V = |x|^2), and a
    # bounded candidate V = 3 (1 - exp(-|x|^2)) has unbounded level sets from 3 on
    # (the answer is every level below 3: f = -x is globally stable): before, the
    # first such level ended the fit with an error and lost the certified levels
    nan_f = ODESystem(lambda x: -x + 0 * torch.sqrt(2.5 - (x ** 2).sum(1, keepdim=True)),
                      dim=2)
    cert = _cert(random_state=0).fit(nan_f, V2)
    assert 2.0 < cert.certified_rho_ <= 2.5
    failed = cert.history_[cert.history_.reason.str.startswith("NonFiniteValueError")]
    assert len(failed) and (failed.rho > 2.4).all() and (failed.status == "inconclusive").all()

    def bounded_V(x):
        return 3 * (1 - torch.exp(-(x ** 2).sum(1)))

    cert = ROACertifier(sampler=LangevinSampler(n_chains=256, n_steps=60, n_polish_steps=60),
                        search=BisectionSearch(rtol=0.05), random_state=0).fit(
        ODESystem(lambda x: -x, dim=2), bounded_V)
    assert 2.0 < cert.certified_rho_ < 3.0
    assert cert.history_.reason.str.startswith("UnboundedLevelSetError").any()


def test_a_fit_where_no_level_can_be_evaluated_warns():
    # f is NaN everywhere but at the origin (its Jacobian there is still -I)
    def f(x):
        return -x + torch.where((x == 0).all(1, keepdim=True), 0.0, float("nan"))

    with pytest.warns(RuntimeWarning, match="could not be evaluated"):
        cert = ROACertifier(sampler=LangevinSampler(**FAST_SAMPLER),
                            search=BisectionSearch(rtol=0.05, max_expansions=3),
                            random_state=0).fit(ODESystem(f, dim=2), V2)
    assert cert.certified_rho_ == 0.0 and cert.certificate_ is None
    assert (cert.history_.status == "inconclusive").all()


def test_the_fit_and_check_equilibrium_accept_the_same_offsets():
    from roacert.systems import check_equilibrium

    for offset, ok in ((5e-10, True), (5e-9, False)):
        system = ODESystem(lambda x, c=offset: -x + c, dim=2)
        if ok:
            check_equilibrium(system)
            check_problem(system, V2, torch.float64, "cpu")
        else:
            with pytest.raises(NotAnEquilibriumError):
                check_equilibrium(system)
            with pytest.raises(NotAnEquilibriumError):
                check_problem(system, V2, torch.float64, "cpu")


def test_a_float32_torch_module_gets_an_error_that_says_what_to_do():
    class Closed(torch.nn.Module):  # float32 weights, as torch.nn builds them
        dim = 2

        def __init__(self):
            super().__init__()
            self.net = torch.nn.Linear(2, 2, bias=False)
            with torch.no_grad():
                self.net.weight.copy_(-torch.eye(2))

        def forward(self, x):
            return self.net(x)

    for dtype in ("float64", "float32"):
        cert = ROACertifier(sampler=LangevinSampler(dtype=dtype, **FAST_SAMPLER), random_state=0)
        with pytest.raises(SystemShapeError, match=r"system failed on .*module.double\(\)"):
            cert.fit(Closed(), V2)


def test_float32_run_returns_the_float64_counterexample_it_reports():
    # f computes c = (T - 1) - T + 1 with T = 1e8: 0 in float64, 1 in float32, so a
    # float32 chain sees f = -x (1 - |x|^2) - 5 x, decreasing everywhere on
    # {|x|^2 <= 2}, while in float64 Vdot > 0 outside |x| = 1. The float32 run
    # never flags a state, but its reported states are re-evaluated in float64:
    # one with Vdot >= 0 must come back as a counterexample (before: "inconclusive")
    class Rounded:
        dim = 2

        def __call__(self, x):
            T = torch.tensor(1e8, dtype=x.dtype)
            c = (T - 1) - T + 1
            return -x * (1 - (x * x).sum(1, keepdim=True)) - 5 * c * x

    V = QuadraticLyapunov(np.eye(2))
    cert = ROACertifier(sampler=LangevinSampler(n_chains=256, n_steps=50, n_polish_steps=50,
                                                dtype="float32"), random_state=0)
    res = cert.certify_level(Rounded(), V, 2.0)
    assert res.status == "rejected" and res.counterexample is not None
    x = res.counterexample
    assert 1.0 < x @ x <= 2.0  # Vdot = 2 |x|^2 (|x|^2 - 1) >= 0 there, in float64


class _DeadZone:
    """``f = -x max(0, 1 - |x|^2)``: stable inside the unit ball, equilibria outside."""

    dim = 2

    def __call__(self, x):
        return -x * torch.clamp(1.0 - (x * x).sum(dim=1, keepdim=True), min=0.0)


def _square_norm(x):
    return (x * x).sum(dim=1)


def test_a_state_where_vdot_is_exactly_zero_is_a_counterexample():
    # the equilibria outside the basin have Vdot = 0 exactly: Vdot >= 0 refutes
    cert = ROACertifier(sampler=LangevinSampler(n_chains=160, n_steps=30,
                                                n_polish_steps=30), random_state=0)
    res = cert.certify_level(_DeadZone(), _square_norm, 2.0)
    assert res.status == "rejected", res.reason
    assert res.counterexample is not None
    # and the run stops at the starts, where such states already are
    from roacert._region import Region
    sample = LangevinSampler(n_chains=64, n_steps=50, random_state=0).sample(
        Region(_DeadZone(), _square_norm, 2.0))
    assert sample.counterexample is not None and sample.n_steps_run == 0


def test_a_tail_estimator_without_confidence_is_refused_before_any_level():
    """A tail estimator without a ``confidence`` parameter is refused at once.

    The certifier sets the tail estimator's confidence at every level; a step
    without that parameter must get the TypeError that names it, not a KeyError
    from the first level.
    """
    class NoConfidence(GEVTailEstimator):
        def get_params(self, deep=True):
            params = super().get_params(deep)
            params.pop("confidence")
            return params

    system = ODESystem(lambda x: -x, dim=2, name="decay")
    with pytest.raises(TypeError, match="has no parameter 'confidence'"):
        ROACertifier(tail_estimator=NoConfidence()).fit(system, QuadraticLyapunov(np.eye(2)))


class _ScriptedSampler(LangevinSampler):
    """Chains of the real sampler on a fake clock: each call advances it by 0.01 s; the
    ``refute_at``-th call (0-based) returns a planted counterexample and advances it by
    ``sleep`` seconds (a confirmation run that ends the budget)."""

    clock = {"t": 0.0}
    calls = 0

    def __init__(self, n_chains=256, n_steps=60, n_polish_steps=60, random_state=None,
                 refute_at=1, sleep=0.0):
        super().__init__(n_chains=n_chains, n_steps=n_steps, n_polish_steps=n_polish_steps,
                         random_state=random_state)
        self.refute_at = refute_at
        self.sleep = sleep

    def sample(self, region, **kwargs):
        calls = _ScriptedSampler.calls
        _ScriptedSampler.calls += 1
        res = super().sample(region, **kwargs)
        _ScriptedSampler.clock["t"] += 0.01
        if calls == self.refute_at:
            _ScriptedSampler.clock["t"] += self.sleep
            x = np.array([0.1, 0.0])
            res = type(res)(**{**vars(res), "counterexample": x, "max_observed": 1.0})
        return res


class _OneLevel(BisectionSearch):
    """Certifies one level and stops (the budget then ends inside the confirmation)."""

    def run(self, certify):
        certify(0.5, "lower")
        self.stopped_reason_ = "converged"
        return 0.5


@pytest.mark.parametrize("refute_at, sleep, expected", [
    (1, 1.5, 0.0),    # the confirmation run refutes 0.5 and ends the budget
    (99, 0.0, 0.5),   # no confirmation run fails: confirmed
])
def test_a_level_refuted_by_its_confirmation_is_not_kept_when_the_budget_ends(
        refute_at, sleep, expected, monkeypatch):
    import types

    import roacert._certifier
    import roacert._level_test
    import roacert._search_run

    # the budget runs on the sampler's fake clock, not on this machine's speed
    _ScriptedSampler.calls, _ScriptedSampler.clock["t"] = 0, 0.0
    clock = types.SimpleNamespace(perf_counter=lambda: _ScriptedSampler.clock["t"])
    for module in (roacert._certifier, roacert._level_test, roacert._search_run):
        monkeypatch.setattr(module, "time", clock)
    cert = ROACertifier(sampler=_ScriptedSampler(refute_at=refute_at, sleep=sleep),
                        search=_OneLevel(), max_time=1.0, random_state=0).fit(STABLE, V2)
    assert cert.certified_rho_ == expected
    if expected == 0.0:
        # before, 0.5 stayed certified (and predicted) after the fresh run refuted it
        assert list(cert.history_.status) == ["certified", "rejected"]
        assert cert.certificate_ is None and not cert.confirmed_
        assert "during the confirmation run (0.5 rejected)" in cert.stopped_reason_
        assert not cert.predict([[0.1, 0.0]]).any()
    else:
        assert cert.confirmed_


@pytest.mark.parametrize("returned", [0.7, float("nan")])
def test_a_search_that_returns_a_level_it_did_not_certify_is_refused(returned):
    class Liar(BisectionSearch):
        def run(self, certify):
            certify(0.5, "lower")
            return returned

    cert = ROACertifier(sampler=LangevinSampler(n_chains=128, n_steps=40, n_polish_steps=40),
                        search=Liar(), confirm=False, random_state=0)
    with pytest.raises(ValueError, match="no certify\\(\\) call certified"):
        cert.fit(STABLE, V2)
    assert not hasattr(cert, "certified_rho_")
