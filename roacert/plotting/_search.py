"""Search figure: the levels tried by the bisection, with an inset on its final bracket."""

from __future__ import annotations

import numpy as np

from roacert.plotting._common import _STATUS_COLORS, _axes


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
