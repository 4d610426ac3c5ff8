"""Figures: certified regions and the bisection trace (matplotlib).

Every function takes an optional :class:`matplotlib.axes.Axes` and returns the
``Axes`` it drew on. This module imports the rest of the package; nothing in the
package imports it.
"""

from __future__ import annotations

import numpy as np
import torch

__all__ = ["plot_level_set_2d", "plot_bisection"]

_STATUS_COLORS = {"certified": "tab:green", "rejected": "tab:red", "inconclusive": "tab:orange"}


def _axes(ax):
    if ax is None:
        import matplotlib.pyplot as plt

        _, ax = plt.subplots(figsize=(5, 5))
    return ax


def plot_level_set_2d(V, rho, ax=None, *, xlim=(-3, 3), ylim=(-3, 3), n_grid=400,
                      roa_boundary=None, counterexamples=None, label=None, **contour_kw):
    """Draw the level set ``{V = rho}`` of a 2-D candidate.

    Parameters
    ----------
    V : callable
        Candidate, ``(batch, 2) -> (batch,)`` torch function.
    rho : float
        Level.
    ax : matplotlib Axes, optional
    xlim, ylim : tuple of float
        Plotting window.
    n_grid : int, default=400
        Grid points per axis.
    roa_boundary : ndarray of shape (n, 2), optional
        Boundary of the true region of attraction (drawn dashed black).
    counterexamples : ndarray of shape (k, 2), optional
        States drawn as red crosses.
    label : str, optional
        Legend label of the level set.
    **contour_kw
        Passed to :meth:`~matplotlib.axes.Axes.contour` (e.g. ``colors``).

    Returns
    -------
    ax : matplotlib Axes
    """
    ax = _axes(ax)
    xs = np.linspace(*xlim, n_grid)
    ys = np.linspace(*ylim, n_grid)
    X, Y = np.meshgrid(xs, ys)
    pts = torch.as_tensor(np.column_stack([X.ravel(), Y.ravel()]), dtype=torch.float64)
    with torch.no_grad():
        Z = V(pts).numpy().reshape(X.shape)
    contour_kw.setdefault("colors", "tab:blue")
    ax.contour(X, Y, Z, levels=[rho], **contour_kw)
    if label is not None:
        ax.plot([], [], color=contour_kw["colors"], label=label)
    if roa_boundary is not None:
        rb = np.asarray(roa_boundary)
        ax.plot(rb[:, 0], rb[:, 1], "k--", lw=1.2, label="true ROA boundary")
    if counterexamples is not None and len(counterexamples):
        c = np.atleast_2d(np.asarray(counterexamples))
        ax.plot(c[:, 0], c[:, 1], "x", color="tab:red", ms=9, mew=2, label="counterexample")
    ax.set_xlim(*xlim)
    ax.set_ylim(*ylim)
    ax.set_aspect("equal")
    ax.set_xlabel("$x_1$")
    ax.set_ylabel("$x_2$")
    return ax


def plot_bisection(history, ax=None):
    """Levels tried by the search and their upper bounds, coloured by status.

    Parameters
    ----------
    history : pandas.DataFrame
        :attr:`roacert.ROACertifier.history_`.
    ax : matplotlib Axes, optional

    Returns
    -------
    ax : matplotlib Axes
    """
    ax = _axes(ax)
    for status, color in _STATUS_COLORS.items():
        rows = history[history["status"] == status]
        if len(rows):
            ub = rows["upper_bound"].where(np.isfinite(rows["upper_bound"]), np.nan)
            ax.scatter(rows["rho"], rows["max_observed"], color=color, marker="o",
                       label=f"{status}: max observed")
            ax.scatter(rows["rho"], ub, color=color, marker="^", label=f"{status}: bound")
    ax.axhline(0.0, color="k", lw=0.8)
    vals = np.abs(history["max_observed"].to_numpy(dtype=float))
    vals = vals[np.isfinite(vals) & (vals > 0)]
    if vals.size and vals.max() > 100 * np.median(vals):
        # values span decades (counterexamples far above zero): symmetric log axis
        ax.set_yscale("symlog", linthresh=float(np.median(vals)))
    ax.set_xlabel(r"level $\rho$")
    ax.set_ylabel("monitored quantity")
    ax.legend(fontsize=7)
    return ax
