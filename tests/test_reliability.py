"""Bad problems end in a typed error or an honest non-certificate; work is never lost."""

import time

import numpy as np
import pytest
import torch

from roacert import BisectionSearch, BlockMaxima, LangevinSampler, ROACertifier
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

FAST = dict(n_chains=256, n_steps=150, n_polish_steps=100)


def _cert(**kw):
    return ROACertifier(sampler=LangevinSampler(**FAST), search=BisectionSearch(rtol=0.05),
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
])
def test_invalid_step_parameters(step, params):
    name = {LangevinSampler: "sampler", BisectionSearch: "search",
            BlockMaxima: "block_maxima"}[step]
    with pytest.raises(ValueError):
        ROACertifier(**{name: step(**params)}).fit(STABLE, V2)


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
    # f is NaN on a ring inside the level set: sampling must stop with a typed error
    def f(x):
        r2 = (x ** 2).sum(1, keepdim=True)
        bad = (r2 > 0.2) & (r2 < 0.3)
        return torch.where(bad, torch.full_like(x, float("nan")), -x)

    system = ODESystem(f, dim=2)
    with pytest.raises(NonFiniteValueError):
        _cert(random_state=0).certify_level(system, V2, 0.5)
