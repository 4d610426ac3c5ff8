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
