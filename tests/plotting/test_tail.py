"""Tail diagnostic figures: QQ, PP, density, return level, endpoint profile."""

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import pytest  # noqa: E402
from fast_settings import legend_labels
from matplotlib.axes import Axes  # noqa: E402

from roacert import (  # noqa: E402
    GEVTailEstimator,
    plotting,  # noqa: E402
)
from roacert.tail import gev_rvs, profile_endpoint_bound  # noqa: E402


# ----------------------------------------------------------------------------- tail
def test_qq_points_band_and_diagonal(maxima, est):
    ax = plotting.plot_qq(maxima, est, band=0.9)
    assert isinstance(ax, Axes)
    pts = [ln for ln in ax.lines if ln.get_label() == "block maxima"][0]
    assert np.allclose(np.sort(pts.get_ydata()), np.sort(maxima))
    assert "90% pointwise band" in legend_labels(ax)
    assert len(ax.collections) == 1  # the band


def test_qq_band_covers_a_correct_model(maxima, est):
    # data drawn from (nearly) the fitted law: most points lie inside the 95% band
    ax = plotting.plot_qq(maxima, est)
    band = ax.collections[0].get_paths()[0].vertices
    ys = [ln for ln in ax.lines if ln.get_label() == "block maxima"][0].get_ydata()
    lo, hi = band[:, 1].min(), band[:, 1].max()
    assert np.mean((ys >= lo) & (ys <= hi)) > 0.9


def test_pp_in_unit_square(maxima, est):
    ax = plotting.plot_pp(maxima, est)
    pts = [ln for ln in ax.lines if ln.get_label() == "block maxima"][0]
    assert np.all((pts.get_ydata() >= 0) & (pts.get_ydata() <= 1))
    assert ax.get_xlim() == (0, 1)
    assert "GOF p" in ax.get_title()


def test_density_marks_endpoint_and_bound(maxima, est):
    ax = plotting.plot_tail_density(maxima, est, threshold=None)
    labels = legend_labels(ax)
    assert any(lab.startswith("endpoint estimate") for lab in labels)
    assert any("upper bound" in lab for lab in labels)
    assert not any(lab.startswith("threshold") for lab in labels)
    assert len(ax.patches) >= 3  # histogram bars
    vlines = {ln.get_label(): ln.get_xdata()[0] for ln in ax.lines if "bound" in ln.get_label()}
    assert list(vlines.values())[0] == pytest.approx(est.upper_bound_)


def test_return_level_flattens_at_endpoint(maxima, est):
    ax = plotting.plot_return_level(maxima, est, n_boot=30)
    fitted = [ln for ln in ax.lines if ln.get_label() == "fitted return level"][0]
    y = fitted.get_ydata()
    assert np.all(np.diff(y) >= -1e-12) and y[-1] <= est.endpoint_ + 1e-9
    assert ax.get_xscale() == "log"
    assert "95% bootstrap band" in legend_labels(ax)
    assert len(plotting.plot_return_level(maxima, est, n_boot=0).collections) == 0


@pytest.mark.parametrize("confidence", [None, 0.9])
def test_endpoint_profile_crosses_cut_at_profile_bound(maxima, est, confidence):
    ax = plotting.plot_endpoint_profile(maxima, est, confidence=confidence)
    curve = [ln for ln in ax.lines if ln.get_label() == "profile deviance"][0]
    gaps, dev = curve.get_xdata(), curve.get_ydata()
    crit = [ln for ln in ax.lines if ln.get_label().startswith("cut at")][0].get_ydata()[0]
    conf = est.confidence if confidence is None else confidence
    bound = profile_endpoint_bound(maxima, conf).value
    assert np.isfinite(bound)
    # the deviance crosses the cut where the profile bound lies, and the bound's line
    # is drawn there (with another confidence than the estimator's too: before, the
    # line stayed at the estimator's bound)
    g_cross = np.interp(crit, dev[np.argmin(dev):], gaps[np.argmin(dev):])
    assert g_cross == pytest.approx(bound - maxima.max(), rel=0.05)
    line = [ln for ln in ax.lines if ln.get_label().startswith("profile bound")][0]
    assert line.get_xdata()[0] == pytest.approx(bound - maxima.max())
    assert np.nanmin(dev) == pytest.approx(0.0, abs=1e-3)  # at the MLE


def test_an_off_scale_threshold_is_named_not_silently_dropped():
    x = -10.0 + 0.1 * gev_rvs(-0.5, 0.0, 1.0, size=60, random_state=2)
    e = GEVTailEstimator(random_state=0, n_gof_bootstrap=19).fit(x)
    for draw in (plotting.plot_tail_density, plotting.plot_return_level):
        labels = legend_labels(draw(x, e, threshold=0.0))
        assert "threshold 0: off scale (not drawn)" in labels
        assert not any(lab.startswith("threshold 0: off") for lab in
                       legend_labels(draw(x, e, threshold=None)))


def test_tail_diagnostics_grid(maxima, est):
    axes = plotting.plot_tail_diagnostics(maxima, est, n_boot=20)
    assert axes.shape == (2, 3)
    assert all(isinstance(a, Axes) for a in axes.ravel())
    assert "upper bound" in axes[1, 2].texts[0].get_text()


def test_tail_fits_estimator_when_none(maxima):
    assert isinstance(plotting.plot_pp(maxima), Axes)


def test_tail_errors(maxima):
    with pytest.raises(ValueError, match="fitted"):
        plotting.plot_qq(maxima, GEVTailEstimator())
    with pytest.raises(ValueError, match="at least two"):
        plotting.plot_pp([1.0])
    with pytest.raises(ValueError, match="6 Axes"):
        _, axs = plt.subplots(1, 2)
        plotting.plot_tail_diagnostics(maxima, axes=axs)


def test_tiny_spread_is_drawn_relative_to_the_maximum(est):
    x = -0.07 + 1e-6 * gev_rvs(-0.5, 0.0, 1.0, size=60, random_state=1)
    e = GEVTailEstimator(random_state=0, n_gof_bootstrap=19).fit(x)
    ax = plotting.plot_qq(x, e)
    assert "- (" in ax.get_xlabel()
    pts = [ln for ln in ax.lines if ln.get_label() == "block maxima"][0]
    assert pts.get_ydata().max() == pytest.approx(0.0)
