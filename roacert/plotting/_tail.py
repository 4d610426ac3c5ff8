"""Tail diagnostics of the block maxima behind one level, alone or on one grid."""

from __future__ import annotations

import numpy as np
from scipy import stats

from roacert.plotting._common import _BOUND_COLOR, _ENDPOINT_COLOR, _axes


def _tail_inputs(maxima, estimator):
    """Validated maxima (sorted ascending) and a fitted tail estimator."""
    x = np.asarray(maxima, dtype=float).reshape(-1)
    if x.size < 2 or not np.isfinite(x).all():
        raise ValueError("maxima must hold at least two finite block maxima")
    if estimator is None:
        from roacert.tail import GEVTailEstimator

        estimator = GEVTailEstimator(random_state=0).fit(x)
    for attr in ("shape_", "loc_", "scale_"):
        if not hasattr(estimator, attr):
            raise ValueError(
                f"estimator must be a fitted GEVTailEstimator (missing `{attr}`); "
                "call estimator.fit(maxima) first")
    if not np.isfinite([estimator.shape_, estimator.loc_, estimator.scale_]).all():
        raise ValueError("the tail estimator holds no GEV fit (degenerate maxima)")
    return np.sort(x), estimator


def _shift(x):
    """Sample maximum when the spread is tiny against it (values are then drawn
    relative to it, so that tick labels stay readable), else 0."""
    ref = float(np.max(x))
    return ref if ref != 0 and np.ptp(x) < 1e-2 * abs(ref) else 0.0


def _shifted(label, shift):
    return f"{label} - ({shift:.8g})" if shift else label


def _plotting_positions(n):
    return np.arange(1, n + 1) / (n + 1.0)


def _order_band(n, band):
    """Pointwise ``band`` interval of the uniform order statistics, Beta(i, n + 1 - i)."""
    i = np.arange(1, n + 1)
    a = (1.0 - band) / 2.0
    return stats.beta.ppf(a, i, n + 1 - i), stats.beta.ppf(1.0 - a, i, n + 1 - i)


def _mark_bounds(ax, est, orientation="v", threshold=0.0, shift=0.0):
    """Lines at the endpoint estimate, the upper bound and the certification threshold."""
    axline = ax.axvline if orientation == "v" else ax.axhline

    def line(value, **kw):
        axline(value - shift, **kw)

    end = getattr(est, "endpoint_", np.nan)
    ub = getattr(est, "upper_bound_", np.nan)
    if np.isfinite(end):
        line(end, color=_ENDPOINT_COLOR, ls="--", lw=1.2, label=f"endpoint estimate {end:.7g}")
    if np.isfinite(ub):
        conf = getattr(est, "confidence", None)
        tag = f"{conf:g} upper bound" if conf is not None else "upper bound"
        line(ub, color=_BOUND_COLOR, lw=1.5, label=f"{tag} {ub:.7g}")
    if threshold is not None:
        line(threshold, color="k", lw=0.8, ls=":", label=f"threshold {threshold:g}")


def plot_qq(maxima, estimator=None, ax=None, *, band=0.95):
    """Quantile-quantile plot of block maxima against the fitted GEV, with a band.

    Parameters
    ----------
    maxima : array-like of shape (n,)
        Block maxima the estimator was fitted on.
    estimator : GEVTailEstimator, default=None
        Fitted estimator; ``None`` fits :class:`~roacert.GEVTailEstimator` with
        its defaults.
    ax : matplotlib.axes.Axes, default=None
        Axes to draw on; a new figure when ``None``.
    band : float, default=0.95
        Coverage of the pointwise band.

    Returns
    -------
    ax : matplotlib.axes.Axes
        The axes drawn on.

    Notes
    -----
    The ``i``-th smallest of ``n`` draws of a continuous law ``F`` is
    ``F^{-1}(U_(i))`` with ``U_(i) ~ Beta(i, n + 1 - i)``; the band maps the
    central ``band`` interval of that Beta law through the fitted quantile
    function. It is pointwise and ignores the uncertainty of the fitted
    parameters, so it is a visual aid, not the goodness-of-fit test (that one is
    ``estimator.gof_pvalue_``, calibrated by a parametric bootstrap).
    """
    from roacert.tail import gev_ppf

    x, est = _tail_inputs(maxima, estimator)
    p = _plotting_positions(x.size)
    lo, hi = _order_band(x.size, band)
    c = _shift(x)
    q = gev_ppf(p, est.shape_, est.loc_, est.scale_) - c
    ax = _axes(ax)
    ax.fill_between(q, gev_ppf(lo, est.shape_, est.loc_, est.scale_) - c,
                    gev_ppf(hi, est.shape_, est.loc_, est.scale_) - c, color="tab:blue",
                    alpha=0.2, label=f"{band:.0%} pointwise band")
    ax.plot(q, q, color="k", lw=1, label="y = x")
    ax.plot(q, x - c, "o", color="tab:blue", ms=3.5, label="block maxima")
    ax.set_xlabel(_shifted("fitted GEV quantile", c))
    ax.set_ylabel(_shifted("empirical quantile", c))
    ax.set_title(f"QQ plot (xi = {est.shape_:.3g})", fontsize=10)
    ax.legend(fontsize=7, loc="upper left")
    return ax


def plot_pp(maxima, estimator=None, ax=None, *, band=0.95):
    """Probability-probability plot of block maxima under the fitted GEV, with a band.

    Parameters
    ----------
    maxima : array-like of shape (n,)
        Block maxima the estimator was fitted on.
    estimator : GEVTailEstimator, default=None
        Fitted estimator; ``None`` fits one with the defaults.
    ax : matplotlib.axes.Axes, default=None
        Axes to draw on; a new figure when ``None``.
    band : float, default=0.95
        Coverage of the pointwise Beta band of the uniform order statistics.

    Returns
    -------
    ax : matplotlib.axes.Axes
        The axes drawn on.

    See Also
    --------
    plot_qq : The same check on the scale of the data; its Notes explain the band.
    """
    from roacert.tail import gev_cdf

    x, est = _tail_inputs(maxima, estimator)
    p = _plotting_positions(x.size)
    lo, hi = _order_band(x.size, band)
    ax = _axes(ax)
    ax.fill_between(p, lo, hi, color="tab:blue", alpha=0.2,
                    label=f"{band:.0%} pointwise band")
    ax.plot([0, 1], [0, 1], color="k", lw=1, label="y = x")
    ax.plot(p, gev_cdf(x, est.shape_, est.loc_, est.scale_), "o", color="tab:blue",
            ms=3.5, label="block maxima")
    ax.set_xlim(0, 1)
    ax.set_ylim(0, 1)
    ax.set_xlabel("empirical probability")
    ax.set_ylabel("fitted GEV probability")
    pv = getattr(est, "gof_pvalue_", np.nan)
    ax.set_title(f"PP plot (GOF p = {pv:.3g})" if np.isfinite(pv) else "PP plot",
                 fontsize=10)
    ax.legend(fontsize=7, loc="upper left")
    return ax


def plot_tail_density(maxima, estimator=None, ax=None, *, bins="auto", threshold=0.0):
    """Histogram of block maxima, the fitted GEV density, the endpoint and the bound.

    Parameters
    ----------
    maxima : array-like of shape (n,)
        Block maxima the estimator was fitted on.
    estimator : GEVTailEstimator, default=None
        Fitted estimator; ``None`` fits one with the defaults.
    ax : matplotlib.axes.Axes, default=None
        Axes to draw on; a new figure when ``None``.
    bins : int or str, default="auto"
        Passed to :meth:`matplotlib.axes.Axes.hist`.
    threshold : float or None, default=0.0
        Certification threshold drawn as a dotted line (a level is certified when
        the bound lies below it); ``None`` draws none. A threshold more than three
        spans of the data away would squash the plot: it is named in the legend
        ("off scale") instead of drawn.

    Returns
    -------
    ax : matplotlib.axes.Axes
        The axes drawn on.
    """
    from roacert.tail import gev_logpdf

    x, est = _tail_inputs(maxima, estimator)
    c = _shift(x)
    ax = _axes(ax)
    ax.hist(x - c, bins=bins, density=True, color="0.75", edgecolor="0.4",
            label="block maxima")
    right = est.endpoint_ if np.isfinite(est.endpoint_) else x.max() + 0.1 * np.ptp(x)
    grid = np.linspace(x.min() - 0.1 * np.ptp(x), right, 400)
    ax.plot(grid - c, np.exp(gev_logpdf(grid, est.shape_, est.loc_, est.scale_)),
            color="tab:blue", lw=1.5, label="fitted GEV density")
    _mark_bounds(ax, est, "v", _threshold_in_view(ax, threshold, x, est), c)
    ax.set_xlabel(_shifted("block maximum", c))
    ax.set_ylabel("density")
    ax.legend(fontsize=7, loc="upper left")
    return ax


def _threshold_in_view(ax, threshold, x, est):
    """The threshold to draw, or None; one off the scale is named in the legend."""
    if threshold is None or _in_view(threshold, x, est):
        return threshold
    ax.plot([], [], " ", label=f"threshold {threshold:g}: off scale (not drawn)")
    return None


def _in_view(threshold, x, est):
    """Whether a threshold line would not squash the plot (within 3 spans of the data)."""
    if threshold is None:
        return False
    top = est.upper_bound_ if np.isfinite(getattr(est, "upper_bound_", np.nan)) else x.max()
    span = max(top - x.min(), np.ptp(x), 1e-300)
    return x.min() - 3 * span <= threshold <= top + 3 * span


def plot_return_level(maxima, estimator=None, ax=None, *, n_boot=200, band=0.95,
                      random_state=0, threshold=0.0):
    """Return-level plot: the level exceeded once in ``T`` blocks, against ``T``.

    Parameters
    ----------
    maxima : array-like of shape (n,)
        Block maxima the estimator was fitted on.
    estimator : GEVTailEstimator, default=None
        Fitted estimator; ``None`` fits one with the defaults.
    ax : matplotlib.axes.Axes, default=None
        Axes to draw on; a new figure when ``None``.
    n_boot : int, default=200
        Parametric-bootstrap refits for the band (``0``: no band).
    band : float, default=0.95
        Coverage of the pointwise band.
    random_state : int or None, default=0
        Seed of the bootstrap.
    threshold : float or None, default=0.0
        Certification threshold drawn as a dotted line; ``None`` draws none; one
        more than three spans of the data away is named in the legend instead.

    Returns
    -------
    ax : matplotlib.axes.Axes
        The axes drawn on.

    Notes
    -----
    For a GEV with ``xi < 0`` the return level ``z_T = F^{-1}(1 - 1/T)`` levels
    off at the right endpoint as ``T`` grows: that plateau is what the certificate
    bounds. The band comes from refitting the restricted GEV to ``n_boot``
    samples drawn from the fitted law (percentiles per ``T``).
    """
    from roacert.tail import gev_ppf, gev_rvs
    from roacert.tail._gev import gev_fit_batch

    x, est = _tail_inputs(maxima, estimator)
    n = x.size
    T = np.logspace(np.log10(1.1), np.log10(max(1e4, 100 * n)), 200)
    p = 1.0 - 1.0 / T
    c = _shift(x)
    ax = _axes(ax)
    if n_boot:
        sims = gev_rvs(est.shape_, est.loc_, est.scale_, size=(int(n_boot), n),
                       random_state=random_state)
        fits = gev_fit_batch(sims)
        ok = np.isfinite(fits["shape"])
        z = gev_ppf(p[None, :], fits["shape"][ok, None], fits["loc"][ok, None],
                    fits["scale"][ok, None])
        a = (1.0 - band) / 2.0
        ax.fill_between(T, np.quantile(z, a, axis=0) - c, np.quantile(z, 1 - a, axis=0) - c,
                        color="tab:blue", alpha=0.2, label=f"{band:.0%} bootstrap band")
    ax.plot(T, gev_ppf(p, est.shape_, est.loc_, est.scale_) - c, color="tab:blue", lw=1.5,
            label="fitted return level")
    ax.plot(1.0 / (1.0 - _plotting_positions(n)), x - c, "o", color="k", ms=3,
            label="block maxima")
    _mark_bounds(ax, est, "h", _threshold_in_view(ax, threshold, x, est), c)
    ax.set_xscale("log")
    ax.set_xlabel("return period T (blocks)")
    ax.set_ylabel(_shifted("return level", c))
    ax.legend(fontsize=7, loc="lower right")
    return ax


def _profile_deviance(x, gaps):
    """``2 [l_hat - l_p(z)]`` at endpoints ``z = max x + gaps`` and at the Gumbel fit."""
    from roacert.tail._gev import _a_guess, _fit_standardised, _profile, _standardise

    y, m, s, ok = _standardise(x[None, :])
    if not ok[0]:
        raise ValueError("the block maxima have zero spread: no profile likelihood")
    g = np.asarray(gaps, dtype=float)[None, :] / s[0]
    with np.errstate(all="ignore"):
        r = _fit_standardised(y)
        mu_g, sigma_g, ll_g = r["gumbel"]
        ll, _, _, _ = _profile(y, g, _a_guess(g, mu_g, sigma_g))
    l_hat = r["loglik"][0]
    return 2.0 * (l_hat - ll[0]), 2.0 * (l_hat - ll_g[0])


def plot_endpoint_profile(maxima, estimator=None, ax=None, *, confidence=None, n_points=200):
    """Profile likelihood of the GEV right endpoint, and the bound it gives.

    Draws the deviance ``2 [l_hat - l_p(z)]`` against the gap ``z - max(maxima)``
    (log axis) with the chi-square cut: the profile-likelihood bound is where the
    curve crosses the cut.

    Parameters
    ----------
    maxima : array-like of shape (n,)
        Block maxima the estimator was fitted on.
    estimator : GEVTailEstimator, default=None
        Fitted estimator, for the endpoint estimate and the bounds; ``None`` fits
        one with the defaults.
    ax : matplotlib.axes.Axes, default=None
        Axes to draw on; a new figure when ``None``.
    confidence : float, default=None
        One-sided confidence of the cut; by default the estimator's.
    n_points : int, default=200
        Endpoints at which the profile is evaluated.

    Returns
    -------
    ax : matplotlib.axes.Axes
        The axes drawn on.

    See Also
    --------
    roacert.tail.profile_endpoint_bound : The bound as a number.

    Notes
    -----
    ``l_p(z)`` maximises the GEV log-likelihood over the scale and ``xi`` in
    ``[-1, 0)`` with the endpoint held at ``z``; ``l_hat`` is the restricted
    maximum. The cut is the chi-square(1) quantile at ``1 - 2 alpha``. The grey
    dashed line is the deviance of the Gumbel fit, the limit of the curve as
    ``z`` grows: when it lies below the cut the bound is infinite.
    """
    x, est = _tail_inputs(maxima, estimator)
    conf = getattr(est, "confidence", 0.99) if confidence is None else float(confidence)
    if not 0 < conf < 1:
        raise ValueError(f"confidence must lie in (0, 1), got {conf!r}")
    crit = float(stats.chi2.ppf(max(1.0 - 2.0 * (1.0 - conf), 0.0), 1))
    spread = np.ptp(x)
    # the profile bound at the confidence of the cut drawn: the estimator's own, or
    # the requested one recomputed (else the line would not sit where the curve
    # crosses the cut)
    bound_profile = getattr(est, "bound_profile_", np.nan)
    if confidence is not None and not np.isclose(conf, getattr(est, "confidence", np.nan)):
        from roacert.tail import profile_endpoint_bound

        bound_profile = profile_endpoint_bound(x, conf).value
    marks = [v - x.max() for v in (getattr(est, "endpoint_", np.nan), bound_profile,
                                   getattr(est, "upper_bound_", np.nan))]
    marks = [g for g in marks if np.isfinite(g) and g > 0]
    lo = min([1e-4 * spread] + [0.2 * g for g in marks])
    hi = max([10.0 * spread] + [5.0 * g for g in marks])
    gaps = np.geomspace(lo, hi, int(n_points))
    dev, dev_gumbel = _profile_deviance(x, gaps)
    ax = _axes(ax)
    ax.plot(gaps, dev, color="tab:blue", lw=1.5, label="profile deviance")
    ax.axhline(crit, color="k", lw=0.8, label=f"cut at {conf:g} ({crit:.3g})")
    if np.isfinite(dev_gumbel):
        ax.axhline(dev_gumbel, color="0.5", ls="--", lw=0.8, label="Gumbel fit (xi = 0)")
    for value, color, ls, name in (
            (getattr(est, "endpoint_", np.nan), _ENDPOINT_COLOR, "--", "endpoint estimate"),
            (bound_profile, _BOUND_COLOR, "-", f"profile bound at {conf:g}")):
        if np.isfinite(value) and value > x.max():
            ax.axvline(value - x.max(), color=color, ls=ls, lw=1.2,
                       label=f"{name} {value:.4g}")
    ax.set_xscale("log")
    finite = dev[np.isfinite(dev)]
    top = max(2.5 * crit, float(np.nanmin(finite)) + 1.0 if finite.size else 2.5 * crit)
    ax.set_ylim(-0.05 * top, top)
    ax.set_xlabel("endpoint z - max(maxima)")
    ax.set_ylabel(r"$2\,[\hat\ell - \ell_p(z)]$")
    ax.legend(fontsize=7, loc="upper right")
    return ax


def plot_tail_diagnostics(maxima, estimator=None, axes=None, *, threshold=0.0, band=0.95,
                          n_boot=200, random_state=0):
    """All tail diagnostics of one level on a 2 x 3 grid, with a summary panel.

    Parameters
    ----------
    maxima : array-like of shape (n,)
        Block maxima the estimator was fitted on.
    estimator : GEVTailEstimator, default=None
        Fitted estimator; ``None`` fits one with the defaults.
    axes : array of matplotlib.axes.Axes of shape (2, 3), default=None
        Axes to draw on; a new 2 x 3 figure when ``None``.
    threshold : float or None, default=0.0
        Certification threshold for the density and return-level panels.
    band : float, default=0.95
        Coverage of the bands.
    n_boot : int, default=200
        Bootstrap refits of the return-level band.
    random_state : int or None, default=0
        Seed of that bootstrap.

    Returns
    -------
    axes : ndarray of matplotlib.axes.Axes of shape (2, 3)
        QQ, PP, density; return level, endpoint profile, summary text.
    """
    x, est = _tail_inputs(maxima, estimator)
    if axes is None:
        import matplotlib.pyplot as plt

        _, axes = plt.subplots(2, 3, figsize=(15, 8.5))
    axes = np.asarray(axes)
    if axes.size != 6:
        raise ValueError(f"axes must hold 6 Axes (a 2 x 3 grid), got {axes.size}")
    flat = axes.ravel()
    plot_qq(x, est, flat[0], band=band)
    plot_pp(x, est, flat[1], band=band)
    plot_tail_density(x, est, flat[2], threshold=threshold)
    plot_return_level(x, est, flat[3], n_boot=n_boot, band=band, random_state=random_state,
                      threshold=threshold)
    plot_endpoint_profile(x, est, flat[4])
    flat[5].axis("off")
    flat[5].text(0.0, 1.0, _tail_summary(x, est), va="top", ha="left", family="monospace",
                 fontsize=9, transform=flat[5].transAxes)
    return axes


def _tail_summary(x, est):
    def g(name):
        return getattr(est, name, np.nan)

    lines = [
        f"block maxima        n = {x.size}",
        f"sample maximum      {x.max():.6g}",
        f"shape xi            {g('shape_'):.4g}",
        f"loc, scale          {g('loc_'):.4g}, {g('scale_'):.4g}",
        f"endpoint estimate   {g('endpoint_'):.6g}",
        f"profile bound       {g('bound_profile_'):.6g}",
        f"order-stat. bound   {g('bound_order_statistic_'):.6g}",
        f"  tail exponent a   {g('tail_exponent_'):.3g}",
        f"upper bound         {g('upper_bound_'):.6g}",
        f"  method            {g('bound_method_')}",
        f"  confidence        {g('confidence')}",
        f"GOF p-value         {g('gof_pvalue_'):.3g}"
        f" ({'passed' if getattr(est, 'gof_passed_', False) else 'rejected'})",
    ]
    reason = getattr(est, "infinite_reason_", None)
    if reason:
        lines.append("infinite because: " + reason[:60])
    return "\n".join(lines)

