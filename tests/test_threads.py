"""The thread rule of a fit: one torch thread for a small problem, restored afterwards."""

import pytest
import torch

from roacert import LangevinSampler, ROACertifier, _threads
from roacert._region import Region
from roacert.exceptions import SystemShapeError
from roacert.lyapunov import QuadraticLyapunov
from roacert.systems import VanDerPol


@pytest.fixture
def two_default_threads(monkeypatch):
    """Two torch threads, taken as the count roacert found at import; no OMP variables."""
    for name in _threads._ENV_VARIABLES:
        monkeypatch.delenv(name, raising=False)
    before = torch.get_num_threads()
    torch.set_num_threads(2)
    monkeypatch.setattr(_threads, "_IMPORT_THREADS", 2)
    yield
    torch.set_num_threads(before)


class _Recording(VanDerPol):
    """Van der Pol that records the torch thread count at every call."""

    def __call__(self, x):
        self.seen.add(torch.get_num_threads())
        return super().__call__(x)


class _Failing(_Recording):
    def __call__(self, x):
        super().__call__(x)
        raise RuntimeError("the system fails")


def _small_certifier():
    return ROACertifier(sampler=LangevinSampler(n_chains=128, n_steps=5, n_polish_steps=2),
                        random_state=0)


def test_small_problem_runs_on_one_thread_and_restores(two_default_threads):
    system = _Recording()
    system.seen = set()
    V = QuadraticLyapunov.from_linearization(VanDerPol())
    _small_certifier().certify_level(system, V, 1.0)
    assert system.seen == {1}
    assert torch.get_num_threads() == 2


def test_sampler_alone_follows_the_rule(two_default_threads):
    system = _Recording()
    system.seen = set()
    region = Region(system, QuadraticLyapunov.from_linearization(VanDerPol()), 1.0)
    system.seen.clear()  # the region's own checks ran outside the sampler
    LangevinSampler(n_chains=128, n_steps=5, n_polish_steps=2, random_state=0).sample(region)
    assert system.seen == {1}
    assert torch.get_num_threads() == 2


def test_thread_count_restored_when_the_fit_raises(two_default_threads):
    system = _Failing()
    system.seen = set()
    V = QuadraticLyapunov.from_linearization(VanDerPol())
    with pytest.raises(SystemShapeError, match="the system fails"):
        _small_certifier().fit(system, V)
    assert system.seen == {1}
    assert torch.get_num_threads() == 2


def test_rule_by_size_and_user_choice(two_default_threads, monkeypatch):
    sampler = LangevinSampler()  # 1024 chains in one chunk
    assert _threads.work_size(2, sampler) == 2048
    assert _threads.threads_for(2048) == 1
    assert _threads.threads_for(_threads.SMALL_WORK) == 2  # large: the current count
    assert _threads.threads_for(None) == 2  # unknown size (no int dim)
    assert _threads.work_size("2", sampler) is None
    monkeypatch.setenv("OMP_NUM_THREADS", "2")  # chosen by the user: kept
    assert _threads.threads_for(2048) == 2
    monkeypatch.delenv("OMP_NUM_THREADS")
    torch.set_num_threads(3)  # changed from the count at import: kept
    with _threads.fit_threads(2, sampler) as n:
        assert n == 3 and torch.get_num_threads() == 3
    assert torch.get_num_threads() == 3
