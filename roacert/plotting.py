"""Figures: certified regions, tail diagnostics and the bisection trace (matplotlib).

Every function takes an optional :class:`matplotlib.axes.Axes` as ``ax`` and
returns the ``Axes`` it drew on (:func:`plot_tail_diagnostics`, which fills a grid
of panels, returns the array of its ``Axes``). Nothing is shown or saved: call
``ax.figure.savefig(...)`` yourself. This module imports the rest of the package;
nothing in the package imports it.

Three families:

* **Regions** -- :func:`plot_level_set_2d` (a level set of a 2-D candidate),
  :func:`plot_certified_region` (the certified set of a fitted
  :class:`~roacert.ROACertifier`, in 2-D or on a 2-D slice of a higher-dimensional
  state space) and :func:`plot_projection` (states projected on two coordinates).
* **Tail diagnostics** of the block maxima behind one level --
  :func:`plot_qq`, :func:`plot_pp`, :func:`plot_tail_density`,
  :func:`plot_return_level`, :func:`plot_endpoint_profile`, and all five with the
  bounds in :func:`plot_tail_diagnostics`.
* **Search** -- :func:`plot_bisection`.
"""

from __future__ import annotations

import numpy as np
import torch
from scipy import stats

__all__ = [
    "plot_level_set_2d",
    "plot_certified_region",
    "plot_projection",
    "plot_qq",
    "plot_pp",
    "plot_tail_density",
    "plot_return_level",
    "plot_endpoint_profile",
    "plot_tail_diagnostics",
    "plot_bisection",
]

_STATUS_COLORS = {"certified": "tab:green", "rejected": "tab:red", "inconclusive": "tab:orange"}
_BOUND_COLOR = "tab:red"
_ENDPOINT_COLOR = "tab:purple"


def _axes(ax, figsize=(5, 5)):
    if ax is None:
        import matplotlib.pyplot as plt

        _, ax = plt.subplots(figsize=figsize)
    return ax


# ----------------------------------------------------------------------------- regions
def _grid(xlim, ylim, n_grid):
    xs = np.linspace(*xlim, n_grid)
    ys = np.linspace(*ylim, n_grid)
    return np.meshgrid(xs, ys)


def _eval_V(V, pts, chunk=200_000):
    # a torch module is evaluated where its parameters are (e.g. on a GPU) and in
    # their dtype (a float32 module refuses float64 input)
    params = V.parameters() if isinstance(V, torch.nn.Module) else iter(())
    first = next(params, None)
    device = first.device if first is not None else torch.device("cpu")
    dtype = first.dtype if first is not None and first.is_floating_point() else torch.float64
    out = []
    for i in range(0, pts.shape[0], chunk):
        x = torch.as_tensor(pts[i:i + chunk], dtype=dtype, device=device)
        with torch.no_grad():
            out.append(V(x).detach().cpu().numpy())
    return np.concatenate(out)


def _check_points(name, X, width=None):
    X = np.atleast_2d(np.asarray(X, dtype=float))
    if X.ndim != 2 or (width is not None and X.shape[1] != width):
        want = f"(n, {width})" if width is not None else "(n, dim)"
        raise ValueError(f"{name} must have shape {want}, got {X.shape}")
    return X


def _check_dims(dims, dim):
    try:
        i, j = (int(d) for d in dims)
    except (TypeError, ValueError):
        raise ValueError(f"dims must be a pair of coordinate indices, got {dims!r}") from None
    if i == j or not (0 <= i < dim and 0 <= j < dim):
        raise ValueError(f"dims must be two different indices in [0, {dim}), got {dims!r}")
    return i, j


def plot_level_set_2d(V, rho, ax=None, *, xlim=(-3, 3), ylim=(-3, 3), n_grid=400,
                      roa_boundary=None, counterexamples=None, samples=None, fill=False,
                      label=None, **contour_kw):
    """Draw the level set ``{V = rho}`` of a 2-D candidate.

    Parameters
    ----------
    V : callable
        Candidate, ``(batch, 2) -> (batch,)`` torch function.
    rho : float
        Level.
    ax : matplotlib.axes.Axes, default=None
        Axes to draw on; a new figure when ``None``.
    xlim, ylim : tuple of float, default=(-3, 3)
        Plotting window.
    n_grid : int, default=400
        Grid points per axis.
    roa_boundary : ndarray of shape (n, 2), default=None
        Boundary of the true region of attraction (drawn dashed black).
    counterexamples : ndarray of shape (k, 2), default=None
        States drawn as red crosses.
    samples : ndarray of shape (m, 2), default=None
        Sample end-states (e.g. chain states), drawn as small grey dots.
    fill : bool, default=False
        Also shade the sublevel set ``{V <= rho}``.
    label : str, default=None
        Legend label of the level set.
    **contour_kw
        Passed to :meth:`matplotlib.axes.Axes.contour` (e.g. ``colors``).

    Returns
    -------
    ax : matplotlib.axes.Axes
        The axes drawn on.

    See Also
    --------
    plot_certified_region : The set certified by a fitted certifier, any dimension.
    """
    dim = getattr(V, "dim", 2)
    if dim != 2:
        raise ValueError(f"plot_level_set_2d needs a 2-D candidate, got dim = {dim}; "
                         "plot_certified_region draws 2-D slices of any dimension")
    ax = _axes(ax)
    X, Y = _grid(xlim, ylim, n_grid)
    Z = _eval_V(V, np.column_stack([X.ravel(), Y.ravel()])).reshape(X.shape)
    if "cmap" not in contour_kw:
        contour_kw.setdefault("colors", "tab:blue")
    colors = contour_kw.get("colors")
    # one colour for the fill and the legend entry: the first of a list
    color = colors[0] if isinstance(colors, (list, tuple)) and len(colors) else colors
    if color is None:  # a colormap: the fill and the legend take its middle colour
        import matplotlib

        color = matplotlib.colormaps[contour_kw["cmap"]](0.5) if isinstance(
            contour_kw["cmap"], str) else contour_kw["cmap"](0.5)
    if fill:
        ax.contourf(X, Y, Z, levels=[-np.inf, rho], colors=[color], alpha=0.15)
    ax.contour(X, Y, Z, levels=[rho], **contour_kw)
    if label is not None:
        ax.plot([], [], color=color, label=label)
    _overlay_2d(ax, roa_boundary, counterexamples, samples, (0, 1))
    ax.set_xlim(*xlim)
    ax.set_ylim(*ylim)
    ax.set_aspect("equal")
    ax.set_xlabel("$x_1$")
    ax.set_ylabel("$x_2$")
    return ax


def _overlay_2d(ax, roa_boundary, counterexamples, samples, dims, projected=False):
    i, j = dims
    if samples is not None and len(samples):
        s = np.atleast_2d(np.asarray(samples, dtype=float))
        ax.plot(s[:, i], s[:, j], ".", color="0.45", ms=2.5, alpha=0.6,
                label="sample end-states" + (" (projected)" if projected else ""))
    if roa_boundary is not None:
        rb = _check_points("roa_boundary", roa_boundary, 2)
        ax.plot(rb[:, 0], rb[:, 1], "k--", lw=1.2, label="true ROA boundary")
    if counterexamples is not None and len(counterexamples):
        c = np.atleast_2d(np.asarray(counterexamples, dtype=float))
        ax.plot(c[:, i], c[:, j], "x", color="tab:red", ms=9, mew=2,
                label="counterexample" + (" (projected)" if projected else ""))


def plot_certified_region(certifier, ax=None, *, dims=(0, 1), origin=None, xlim=None,
                          ylim=None, n_grid=200, true_roa=None, roa_boundary=None,
                          samples=None, show_counterexamples=True, label=None,
                          color="tab:green"):
    """Shade the set certified by a fitted certifier on a 2-D slice of the state space.

    The slice is the plane through ``origin`` spanned by the coordinate axes
    ``dims``; for a 2-D system with the default arguments it is the whole plane.
    Membership is :meth:`ROACertifier.predict <roacert.ROACertifier.predict>`, so
    what is shaded is exactly what the certificate covers.

    Parameters
    ----------
    certifier : ROACertifier
        A fitted certifier (``certified_rho_`` and ``predict``).
    ax : matplotlib.axes.Axes, default=None
        Axes to draw on; a new figure when ``None``.
    dims : tuple of int, default=(0, 1)
        The two coordinates spanning the slice.
    origin : array-like of shape (dim,), default=None
        A point of the slice; the origin when ``None``.
    xlim, ylim : tuple of float, default=None
        Window; by default 1.3 times the bounding box of the certified set's
        section by the slice, about its centre (``base`` plus or minus 3 when the
        slice holds no certified state).
    n_grid : int, default=200
        Grid points per axis.
    true_roa : callable, default=None
        ``true_roa(X) -> bool array`` for states ``X`` of shape ``(n, dim)``, e.g.
        :meth:`VanDerPol.in_roa <roacert.systems.VanDerPol.in_roa>`; its boundary on
        the slice is drawn dashed black.
    roa_boundary : ndarray of shape (n, 2), default=None
        A boundary curve already in slice coordinates (drawn dashed black).
    samples : ndarray of shape (m, dim), default=None
        Sample end-states, drawn projected onto ``dims``.
    show_counterexamples : bool, default=True
        Mark the counterexamples of the rejected levels (projected onto ``dims``).
    label : str, default=None
        Legend label of the certified set; by default ``"certified V <= rho"``.
    color : str, default="tab:green"
        Colour of the certified set.

    Returns
    -------
    ax : matplotlib.axes.Axes
        The axes drawn on.

    Notes
    -----
    In more than two dimensions the slice shows the certified set intersected with
    a plane, and counterexamples or samples are projections: a point drawn inside
    the shaded area need not lie in the slice.
    """
    from sklearn.utils.validation import check_is_fitted

    check_is_fitted(certifier, "certified_rho_")
    dim = int(certifier.n_features_in_)
    if dim < 2:
        raise ValueError("plot_certified_region needs a state of dimension >= 2")
    i, j = _check_dims(dims, dim)
    base = np.zeros(dim) if origin is None else np.asarray(origin, dtype=float).reshape(-1)
    if base.shape != (dim,):
        raise ValueError(f"origin must have shape ({dim},), got {base.shape}")
    rho = float(certifier.certified_rho_)
    if xlim is None or ylim is None:
        box = _section_box(certifier, (i, j), dim, base)
        if box is None:  # nothing certified in this slice: a window around base
            centre, half = base[[i, j]], np.array([3.0, 3.0]) / 1.3
        else:
            centre, half = box
        xlim = ((centre[0] - 1.3 * half[0], centre[0] + 1.3 * half[0]) if xlim is None
                else xlim)
        ylim = ((centre[1] - 1.3 * half[1], centre[1] + 1.3 * half[1]) if ylim is None
                else ylim)
    ax = _axes(ax)
    X, Y = _grid(xlim, ylim, n_grid)
    pts = np.repeat(base[None, :], X.size, axis=0)
    pts[:, i] = X.ravel()
    pts[:, j] = Y.ravel()
    # the ratio |x| / s(x / |x|) is at most 1 exactly where ``predict`` is True, and
    # continuous across the boundary: its contour at 1 is smooth where a contour of
    # the 0/1 membership would be a staircase of grid cells
    ratio = certifier._radial_ratio(pts).reshape(X.shape)
    if (ratio <= 1).any():
        field = np.minimum(ratio, 2.0)
        ax.contourf(X, Y, field, levels=[-np.inf, 1.0], colors=[color], alpha=0.3)
        ax.contour(X, Y, field, levels=[1.0], colors=[color], linewidths=1.5)
    ax.fill([], [], color=color, alpha=0.3,
            label=label if label is not None else f"certified $V \\leq {rho:.4g}$")
    if true_roa is not None:
        roa = np.asarray(true_roa(pts), dtype=float).reshape(X.shape)
        if 0 < roa.mean() < 1:
            ax.contour(X, Y, roa, levels=[0.5], colors="k", linestyles="--", linewidths=1.2)
        ax.plot([], [], "k--", lw=1.2, label="true ROA boundary")
    counterexamples = None
    if show_counterexamples:
        found = [r.counterexample for r in getattr(certifier, "results_", [])
                 if r.counterexample is not None]
        counterexamples = np.array(found) if found else None
    _overlay_2d(ax, roa_boundary, counterexamples, samples, (i, j), projected=dim > 2)
    ax.set_xlim(*xlim)
    ax.set_ylim(*ylim)
    ax.set_aspect("equal")
    ax.set_xlabel(f"$x_{{{i + 1}}}$")
    ax.set_ylabel(f"$x_{{{j + 1}}}$")
    if dim > 2:
        where = ("the origin" if not np.any(base) else
                 "x = " + np.array2string(base, precision=3, threshold=6))
        ax.set_title(f"slice through {where}, coordinates {i + 1} and {j + 1} of {dim}",
                     fontsize=9)
    return ax


def _section_box(certifier, dims, dim, base, n_directions=72):
    """Centre and half-widths of the certified set's section by the slice, or None.

    The reach of the set is bisected along ``n_directions`` directions of the
    slice from an anchor inside it: ``base`` when it is certified, else the point
    of the slice whose ``dims`` coordinates are 0. None when neither is certified.
    """
    i, j = dims
    if certifier.certified_rho_ <= 0:
        return None
    anchor = np.array(base, dtype=float)
    if not certifier.predict(anchor[None])[0]:
        anchor[[i, j]] = 0.0
        if not certifier.predict(anchor[None])[0]:
            return None
    theta = np.linspace(0.0, 2.0 * np.pi, int(n_directions), endpoint=False)
    D = np.zeros((theta.size, dim))
    D[:, i], D[:, j] = np.cos(theta), np.sin(theta)
    hi = np.ones(theta.size)
    for _ in range(40):  # grow each direction's reach until it leaves the set
        inside = certifier.predict(anchor + hi[:, None] * D) & (hi < 1e6)
        if not inside.any():
            break
        hi = np.where(inside, 2.0 * hi, hi)
    lo = np.zeros(theta.size)
    for _ in range(30):
        mid = 0.5 * (lo + hi)
        inside = certifier.predict(anchor + mid[:, None] * D)
        lo, hi = np.where(inside, mid, lo), np.where(inside, hi, mid)
    pts = anchor[[i, j]] + hi[:, None] * D[:, [i, j]]
    low = np.minimum(pts.min(axis=0), anchor[[i, j]])
    high = np.maximum(pts.max(axis=0), anchor[[i, j]])
    return 0.5 * (low + high), np.maximum(0.5 * (high - low), 1e-12)


def plot_projection(states, ax=None, *, dims=(0, 1), values=None, counterexamples=None,
                    label="states", cmap="viridis", **scatter_kw):
    """Scatter states of any dimension projected onto two coordinates.

    Parameters
    ----------
    states : array-like of shape (n, dim)
        E.g. chain end-states (``SampleResult.states``) or counterexamples.
    ax : matplotlib.axes.Axes, default=None
        Axes to draw on; a new figure when ``None``.
    dims : tuple of int, default=(0, 1)
        The two coordinates shown.
    values : array-like of shape (n,), default=None
        Colour each state by a value (e.g. the monitored quantity); a colour bar
        is added.
    counterexamples : array-like of shape (k, dim), default=None
        Drawn as red crosses.
    label : str, default="states"
        Legend label of the scatter.
    cmap : str, default="viridis"
        Colour map used with ``values``.
    **scatter_kw
        Passed to :meth:`matplotlib.axes.Axes.scatter`.

    Returns
    -------
    ax : matplotlib.axes.Axes
        The axes drawn on.
    """
    S = _check_points("states", states)
    i, j = _check_dims(dims, S.shape[1])
    ax = _axes(ax)
    scatter_kw.setdefault("s", 8)
    if values is not None:
        v = np.asarray(values, dtype=float).reshape(-1)
        if v.shape[0] != S.shape[0]:
            raise ValueError(f"values must have {S.shape[0]} entries, got {v.shape[0]}")
        sc = ax.scatter(S[:, i], S[:, j], c=v, cmap=cmap, label=label, **scatter_kw)
        ax.figure.colorbar(sc, ax=ax, shrink=0.8)
    else:
        scatter_kw.setdefault("color", "tab:blue")
        ax.scatter(S[:, i], S[:, j], label=label, **scatter_kw)
    if counterexamples is not None and len(counterexamples):
        c = _check_points("counterexamples", counterexamples, S.shape[1])
        ax.plot(c[:, i], c[:, j], "x", color="tab:red", ms=9, mew=2, label="counterexample")
    ax.set_xlabel(f"$x_{{{i + 1}}}$")
    ax.set_ylabel(f"$x_{{{j + 1}}}$")
    return ax


# ----------------------------------------------------------------------------- tail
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


# ----------------------------------------------------------------------------- search
def plot_bisection(history, ax=None, *, annotate=True, zoom="auto"):
    """Levels tried by the search: observed maxima and bounds, coloured by status.

    Parameters
    ----------
    history : pandas.DataFrame or ROACertifier
        :attr:`ROACertifier.history_ <roacert.ROACertifier>`, or a fitted
        certifier (its ``history_`` is used and its ``certified_rho_`` is marked).
    ax : matplotlib.axes.Axes, default=None
        Axes to draw on; a new figure when ``None``.
    annotate : bool, default=True
        Number the levels in the order they were tried.
    zoom : {"auto"} or bool, default="auto"
        Add an inset that magnifies the search's final bracket: the largest
        certified level, the smallest level above it that was not certified, and
        the levels near them. With ``"auto"``, only when those levels crowd: at
        least three of them span less than a tenth of the levels' range in both
        ``rho`` and the monitored quantity. The inset goes in the corner that
        hides the fewest levels; nothing is drawn without such a bracket.

    Returns
    -------
    ax : matplotlib.axes.Axes
        The axes drawn on (the inset, if any, is in ``ax.child_axes``).

    Notes
    -----
    Dots are the largest monitored value the chains saw (at or above zero means a
    counterexample), triangles the upper confidence bounds (certified when below
    zero). Infinite bounds are drawn as hollow triangles at the top edge; levels of
    the confirmation stage have a black edge.
    """
    certified_rho = None
    if hasattr(history, "get_params"):  # an estimator: it must be fitted
        from sklearn.utils.validation import check_is_fitted

        check_is_fitted(history, "history_")
    if hasattr(history, "history_"):
        certified_rho = getattr(history, "certified_rho_", None)
        history = history.history_
    for col in ("rho", "status", "upper_bound", "max_observed"):
        if col not in getattr(history, "columns", ()):
            raise ValueError(f"history must be ROACertifier.history_ (missing column {col!r})")
    if not (zoom == "auto" or isinstance(zoom, bool)):
        raise ValueError(f"zoom must be 'auto', True or False, got {zoom!r}")
    ax = _axes(ax, figsize=(6, 4))
    _draw_levels(ax, history, certified_rho, annotate)
    vals = np.abs(history["max_observed"].to_numpy(dtype=float))
    vals = vals[np.isfinite(vals) & (vals > 0)]
    if vals.size and vals.max() > 100 * np.median(vals):
        # values span decades (counterexamples far above zero): symmetric log axis
        ax.set_yscale("symlog", linthresh=float(np.median(vals)))
    ax.set_xlabel(r"level $\rho$")
    ax.set_ylabel("monitored quantity")
    ax.legend(fontsize=7, loc="upper left")
    window = _zoom_window(history, zoom, certified_rho)
    if window is not None:
        inset = ax.inset_axes(_emptiest_corner(ax, history))
        _draw_levels(inset, history, certified_rho, annotate)
        inset.set_xlim(*window[0])
        inset.set_ylim(*window[1])
        inset.tick_params(labelsize=6)
        inset.set_title("final bracket", fontsize=7)
        ax.indicate_inset_zoom(inset, edgecolor="0.5")
    return ax


def _emptiest_corner(ax, history):
    """Bounds of an inset in the corner of ``ax`` that hides the fewest levels.

    The corners are tried lower right, upper right, lower left (the legend holds
    the upper left); a margin left of and below each one keeps the inset's tick
    labels off the points too.
    """
    ax.autoscale_view()
    pts = np.column_stack([
        np.tile(history["rho"].to_numpy(dtype=float), 2),
        np.concatenate([history["max_observed"].to_numpy(dtype=float),
                        history["upper_bound"].to_numpy(dtype=float)])])
    pts = pts[np.isfinite(pts).all(axis=1)]
    frac = (ax.transScale + ax.transLimits).transform(pts) if pts.size else pts
    corners = ([0.6, 0.07, 0.37, 0.4], [0.6, 0.52, 0.37, 0.4], [0.12, 0.07, 0.37, 0.4])

    def hidden(c):
        x0, y0, w, h = c
        return int(np.sum((frac[:, 0] > x0 - 0.09) & (frac[:, 0] < x0 + w)
                          & (frac[:, 1] > y0 - 0.07) & (frac[:, 1] < y0 + h)))

    return min(corners, key=hidden)


def _zoom_window(history, zoom, certified_rho=None):
    """``((x0, x1), (y0, y1))`` around the search's final bracket, or None.

    The bracket is the certified level (``certified_rho`` when given: the level a
    confirmation stepped down to; else the largest certified one) and the
    smallest level above it that was not certified; the window spans 3.5 bracket
    widths below it and one above, and the values of the levels inside it (and
    zero).
    """
    if zoom is False:
        return None
    rho = history["rho"].to_numpy(dtype=float)
    ok = (history["status"] == "certified").to_numpy()
    if not ok.any() or ok.all():
        return None
    best = float(certified_rho) if certified_rho else rho[ok].max()
    above = rho[~ok & (rho > best)]
    if not above.size:
        return None
    width = above.min() - best
    x0, x1 = best - 3.5 * width, above.min() + width
    inside = (rho >= x0) & (rho <= x1)
    values = np.concatenate([history["max_observed"].to_numpy(dtype=float),
                             history["upper_bound"].to_numpy(dtype=float)])
    y_in = np.concatenate([values[np.tile(inside, 2)], [0.0]])
    y_in, values = y_in[np.isfinite(y_in)], values[np.isfinite(values)]
    span_x = np.ptp(rho)
    span_y = np.ptp(np.concatenate([values, [0.0]]))
    if zoom == "auto" and not (inside.sum() >= 3 and x1 - x0 < 0.1 * span_x
                               and np.ptp(y_in) < 0.1 * span_y):
        return None
    pad = 0.15 * max(np.ptp(y_in), 1e-3 * span_y, np.finfo(float).tiny)
    return (x0, x1), (y_in.min() - pad, y_in.max() + pad)


def _draw_levels(ax, history, certified_rho, annotate):
    """The scatter of :func:`plot_bisection` on ``ax``."""
    import matplotlib.transforms as mtransforms

    top = mtransforms.blended_transform_factory(ax.transData, ax.transAxes)
    confirm = (history["stage"] == "confirm").to_numpy() if "stage" in history else None
    for status, color in _STATUS_COLORS.items():
        sel = (history["status"] == status).to_numpy()
        if not sel.any():
            continue
        rows = history[sel]
        edge = np.where(confirm[sel], "k", color) if confirm is not None else color
        ax.scatter(rows["rho"], rows["max_observed"], color=color, edgecolors=edge,
                   marker="o", label=f"{status}: max observed")
        ub = rows["upper_bound"].to_numpy(dtype=float)
        fin = np.isfinite(ub)
        if fin.any():
            ax.scatter(rows["rho"].to_numpy()[fin], ub[fin], color=color, marker="^",
                       edgecolors=np.asarray(edge)[fin] if np.ndim(edge) else edge,
                       label=f"{status}: bound")
        inf = np.isinf(ub)
        if inf.any():
            ax.scatter(rows["rho"].to_numpy()[inf], np.full(inf.sum(), 0.97), marker="^",
                       facecolors="none", edgecolors=color, transform=top,
                       label=f"{status}: bound = inf")
    ax.axhline(0.0, color="k", lw=0.8)
    if certified_rho is not None and certified_rho > 0:
        ax.axvline(certified_rho, color="tab:green", ls="--", lw=1,
                   label=f"certified rho = {certified_rho:.4g}")
    if annotate:
        pairs = zip(history["rho"], history["max_observed"], strict=True)
        for k, (r, m) in enumerate(pairs, start=1):
            if np.isfinite(m):
                ax.annotate(str(k), (r, m), textcoords="offset points", xytext=(3, 3),
                            fontsize=6, color="0.3", annotation_clip=True)
