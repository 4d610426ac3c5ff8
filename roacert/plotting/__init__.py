"""Figures: certified regions, tail diagnostics and the bisection trace (matplotlib).

Every function takes an optional :class:`matplotlib.axes.Axes` as ``ax`` and
returns the ``Axes`` it drew on (:func:`plot_tail_diagnostics`, which fills a grid
of panels, returns the array of its ``Axes``). Nothing is shown or saved: call
``ax.figure.savefig(...)`` yourself. This subpackage imports the rest of the package;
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

from roacert.plotting._regions import plot_certified_region, plot_level_set_2d, plot_projection
from roacert.plotting._search import plot_bisection
from roacert.plotting._tail import (
    plot_endpoint_profile,
    plot_pp,
    plot_qq,
    plot_return_level,
    plot_tail_density,
    plot_tail_diagnostics,
)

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
