"""Goodness of fit: no plug-in p-value anywhere, calibrated p-values are uniform under H0."""

import pathlib
import re

import numpy as np
import pytest
from scipy import stats

import roacert
from roacert.tail import GEVTailEstimator, gev_fit, gof_pvalue, gof_pvalues
from roacert.tail._gev import gev_rvs

PACKAGE = pathlib.Path(roacert.__file__).parent
# scipy's one-sample EDF tests assume a known law; with fitted parameters plugged in
# their p-values are invalid (benchmarks/coverage.py --only gof, column "KS plug-in").
PLUG_IN = re.compile(r"\b(kstest|ks_1samp|cramervonmises|anderson|ks_2samp)\s*\(")


def test_plug_in_edf_tests_are_not_used_in_the_package():
    offenders = [str(p) for p in PACKAGE.rglob("*.py") if PLUG_IN.search(p.read_text())]
    assert offenders == []


def test_estimator_never_calls_scipy_edf_tests(monkeypatch):
    def forbidden(*args, **kwargs):
        raise AssertionError("a plug-in scipy goodness-of-fit test was called")

    for name in ("kstest", "ks_1samp", "cramervonmises", "anderson"):
        monkeypatch.setattr(stats, name, forbidden)
    x = gev_rvs(-0.5, 0.0, 1.0, size=60, random_state=0)
    for gof in ("ks", "cvm", "ad"):
        GEVTailEstimator(gof=gof, n_gof_bootstrap=19, random_state=0).fit(x)


def test_default_statistic_is_anderson_darling():
    # The most powerful measured (see the GEVTailEstimator docstring for the figures).
    assert GEVTailEstimator().gof == "ad"


def test_gof_pvalues_shares_refits_with_gof_pvalue():
    x = gev_rvs(-0.4, 0.0, 1.0, size=80, random_state=1)
    fit = gev_fit(x)
    many = gof_pvalues(x, fit, n_boot=49, random_state=3)
    for name in ("ks", "cvm", "ad"):
        one = gof_pvalue(x, fit, statistic=name, n_boot=49, random_state=3)
        assert one == many[name]


def test_calibrated_pvalues_uniform_under_h0():
    # R samples from a GEV (H0 true), p-values on the grid j / 20 (19 refits).
    # Under exact calibration P(p <= 0.1) = 2/20 = 0.1 and P(p <= 0.5) = 10/20.
    # Tolerance: two-sided binomial(R, q) acceptance region at level 1e-3 / 2
    # per count (Bonferroni over the 2 counts), so a correct test fails this with
    # probability <= 1e-3. The measured size of the calibration is 0.01-0.09 at
    # 5% (benchmarks/results/coverage_gof_reps120.log), well inside the region.
    R, alpha = 100, 1e-3 / 2
    rng = np.random.default_rng(7)
    pvals = []
    for _ in range(R):
        xi = rng.uniform(-0.9, -0.1)
        x = gev_rvs(xi, 0.0, 1.0, size=50, random_state=rng)
        pvals.append(gof_pvalue(x, statistic="cvm", n_boot=19,
                                random_state=int(rng.integers(2**31 - 1))).pvalue)
    pvals = np.asarray(pvals)
    for q in (0.1, 0.5):
        count = int(np.sum(pvals <= q + 1e-12))
        lo = stats.binom.ppf(alpha / 2, R, q)
        hi = stats.binom.isf(alpha / 2, R, q)
        assert lo <= count <= hi, (q, count, lo, hi)


@pytest.mark.slow
def test_default_statistic_detects_two_basin_mixture():
    # Power of the default (AD) against a 0.7/0.3 mixture of two GEV populations
    # at n = 100, measured 0.98 by benchmarks/coverage.py --quick; require more than
    # half the rejections out of 40 (a binomial(40, 0.8) count is >= 21 with
    # probability > 1 - 1e-5).
    rng = np.random.default_rng(11)
    rej = 0
    for _ in range(40):
        mix = rng.uniform(size=100) < 0.7
        x = np.where(mix, gev_rvs(-0.5, 0, 1, size=100, random_state=rng),
                     gev_rvs(-0.5, 2.5, 0.3, size=100, random_state=rng))
        est = GEVTailEstimator(n_gof_bootstrap=99, random_state=int(rng.integers(1000)))
        rej += not est.fit(x).gof_passed_
    assert rej >= 21


def test_anderson_darling_statistic_is_the_textbook_formula():
    from roacert.tail._gof import _edf_statistics

    u = np.array([[0.1, 0.5, 0.7, 0.95]])
    n, i, us = 4, np.arange(1, 5), np.sort(u[0])
    ref = -n - np.sum((2 * i - 1) * (np.log(us) + np.log(1 - us[::-1]))) / n
    np.testing.assert_allclose(_edf_statistics(u, "ad")[0], ref, rtol=1e-12)


def test_the_pvalue_of_a_clear_misfit_is_small():
    # one sample of the slow power study's mixture: the calibration tests cannot see
    # a p-value computed as 1 - p (also uniform under H0); this one can (0.01 = 1/100
    # here, the smallest value 99 bootstrap refits give)
    rng = np.random.default_rng(11)
    mix = rng.uniform(size=100) < 0.7
    x = np.where(mix, gev_rvs(-0.5, 0, 1, size=100, random_state=rng),
                 gev_rvs(-0.5, 2.5, 0.3, size=100, random_state=rng))
    assert gof_pvalue(x, statistic="ad", n_boot=99, random_state=0).pvalue <= 0.05


def test_failed_refits_count_against_the_fit(monkeypatch):
    import roacert.tail._gof as gof_module

    x = gev_rvs(-0.3, 0.0, 1.0, size=60, random_state=0)
    fit = gev_fit(x)
    good = gof_pvalue(x, fit, n_boot=49, random_state=1).pvalue
    real = gof_module.gev_fit_batch

    def failing(sims):
        out = dict(real(sims))
        out["shape"] = np.full_like(out["shape"], np.nan)  # every refit failed
        return out

    monkeypatch.setattr(gof_module, "gev_fit_batch", failing)
    # nothing was checked: the smallest p-value, never a pass (before: p = 1)
    assert gof_pvalue(x, fit, n_boot=49, random_state=1).pvalue == pytest.approx(1 / 50)
    assert good > 1 / 50
