"""Bisection search on a known monotone answer."""

import pytest
from sklearn.base import clone

from roacert import BisectionSearch


def _oracle(threshold, calls):
    def certify(rho, stage):
        calls.append((rho, stage))
        return rho <= threshold
    return certify


@pytest.mark.parametrize("threshold", [1e-3, 0.7, 3.3, 250.0])
def test_finds_threshold_within_rtol(threshold):
    calls = []
    rho = BisectionSearch(rtol=0.01).run(_oracle(threshold, calls))
    assert rho <= threshold
    assert rho >= threshold / 1.01 / (1 + 1e-12)
    assert all(stage in ("lower", "upper", "bisection") for _, stage in calls)


def test_bracket_given():
    calls = []
    rho = BisectionSearch(rho_low=0.5, rho_high=4.0, rtol=1e-3).run(_oracle(2.0, calls))
    assert abs(rho - 2.0) <= 2e-3
    assert calls[0] == (0.5, "lower")


def test_nothing_certified_returns_zero():
    assert BisectionSearch(max_expansions=4).run(lambda rho, s: False) == 0.0


def test_invalid_bracket_and_params():
    with pytest.raises(ValueError):
        BisectionSearch(rho_low=2.0, rho_high=1.0).run(lambda r, s: True)
    with pytest.raises(ValueError):
        BisectionSearch(rtol=-1).run(lambda r, s: True)
    assert clone(BisectionSearch(rtol=0.2)).rtol == 0.2


@pytest.mark.parametrize("threshold", [1e-3, 0.05, 0.9999, 1.0, 3.3])
@pytest.mark.parametrize("bracket", [{}, {"rho_high": 8.0}])
def test_no_level_is_asked_twice(threshold, bracket):
    calls = []
    BisectionSearch(rtol=0.01, **bracket).run(_oracle(threshold, calls))
    levels = [rho for rho, _ in calls]
    assert len(levels) == len(set(levels))


@pytest.mark.parametrize("rho_high", [None, 8.0])
def test_failed_first_level_bounds_the_bracket(rho_high):
    # the first level fails: every later level lies below it and none is an
    # upward step; with a threshold just under 1 the search needs the first level,
    # one shrink and seven bisection steps on [0.1, 1] (it stops when the width is at
    # most 0.01 lo, lo near 0.99: 0.9 / 2**7 = 0.007 is, 0.9 / 2**6 = 0.014 is not)
    calls = []
    rho = BisectionSearch(rho_high=rho_high, rtol=0.01).run(_oracle(0.9999, calls))
    first = 1.0 if rho_high is None else min(1.0, rho_high / 2.0)
    assert calls[0] == (first, "lower")
    assert all(level < first for level, _ in calls[1:])
    assert "upper" not in {stage for _, stage in calls}
    assert 0.9999 / 1.01 <= rho <= 0.9999
    assert len(calls) == 9


def test_stopped_reason_says_how_the_search_ended():
    # a threshold: levels <= t are certified
    def run(t, **kw):
        search = BisectionSearch(**kw)
        return search.run(lambda rho, stage: rho <= t), search.stopped_reason_

    rho, why = run(1.7)
    assert why == "converged" and 1.7 * 0.99 <= rho <= 1.7
    rho, why = run(float("inf"), max_expansions=5)
    assert rho == 2.0 ** 5 and "every level up to 32 is certified" in why
    rho, why = run(float("inf"), rho_low=0.5, rho_high=1.0)
    assert rho == 1.0 and "rho_high=1 is certified" in why
    rho, why = run(0.0, max_expansions=3)
    assert rho == 0.0 and "no level was certified" in why
    rho, why = run(1.7, max_iter=2)
    assert rho < 1.7 and "max_iter=2" in why


def test_bisection_stops_when_the_bracket_is_within_rtol_of_its_lower_end():
    # (hi - lo) <= rtol * lo, as documented: with rtol = 0.5 the bracket
    # [1.0, 1.6] is bisected once more (to 1.3), [1.3, 1.6] is not
    rho = BisectionSearch(initial_level=1.0, rtol=0.5, growth=1.6).run(
        lambda r, stage: r <= 1.5)
    assert rho == pytest.approx(1.3)


def test_a_given_rho_low_is_tested_as_it_is():
    # before, rho_low = 3 with rho_high = 4 was replaced by rho_high / growth = 2
    calls = []
    rho = BisectionSearch(rho_low=3.0, rho_high=4.0, rtol=0.01).run(_oracle(3.5, calls))
    assert calls[0] == (3.0, "lower")
    assert 3.5 / 1.01 <= rho <= 3.5


@pytest.mark.parametrize("n", [1, 3])
def test_max_expansions_counts_divisions_after_the_first_level(n):
    calls = []
    search = BisectionSearch(max_expansions=n)
    assert search.run(_oracle(0.0, calls)) == 0.0
    assert [stage for _, stage in calls] == ["lower"] * (n + 1)
    assert f"max_expansions={n} divisions" in search.stopped_reason_


def test_a_bracket_at_float_resolution_asks_no_level_twice():
    calls = []
    search = BisectionSearch(rho_high=2.0, rtol=1e-300, max_iter=200)
    rho = search.run(_oracle(1.3, calls))
    levels = [r for r, _ in calls]
    assert len(levels) == len(set(levels))  # before: 28 repeats
    assert rho <= 1.3 and "floating-point resolution" in search.stopped_reason_
