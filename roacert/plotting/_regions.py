"""Region figures: level sets of 2-D candidates, certified sets on 2-D slices, projections."""

from __future__ import annotations

import numpy as np

from roacert.plotting._common import _axes, _check_dims, _check_points, _eval_V, _grid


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

