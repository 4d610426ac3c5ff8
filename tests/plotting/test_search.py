"""Figures of the bisection search."""

import matplotlib

matplotlib.use("Agg")
import numpy as np  # noqa: E402
import pandas as pd  # noqa: E402
import pytest  # noqa: E402
from fast_settings import legend_labels

from roacert import (  # noqa: E402
    ROACertifier,
    plotting,  # noqa: E402
)


# ----------------------------------------------------------------------------- search
def test_bisection_from_certifier(vdp_cert):
    cert, _ = vdp_cert
    ax = plotting.plot_bisection(cert)
    labels = legend_labels(ax)
    assert any(lab.startswith("certified rho") for lab in labels)
    assert "certified: max observed" in labels
    assert len(ax.texts) == len(cert.history_)  # one number per level tried


def test_bisection_zoom_inset_magnifies_the_final_bracket():
    # the crowded end of a bisection: levels halving toward 2.3
    rho = [1.0, 2.0, 4.0, 3.0, 2.5, 2.25, 2.375, 2.3125, 2.28125, 2.296875]
    exact = 2.3
    hist = pd.DataFrame({"rho": rho, "stage": ["lower"] + ["upper"] * 2 + ["bisect"] * 7,
                         "status": ["certified" if r < exact else "rejected" for r in rho],
                         "max_observed": [0.3 * (r - exact) for r in rho]})
    hist["upper_bound"] = np.where(hist["status"] == "certified",
                                   hist["max_observed"] + 1e-3, np.nan)
    ax = plotting.plot_bisection(hist)
    (inset,) = ax.child_axes
    x0, x1 = inset.get_xlim()
    # the final bracket (2.296875 certified, 2.3125 not) and the levels just below it
    assert x0 < 2.25 and 2.3125 < x1
    assert x1 - x0 < 0.1 * (max(rho) - min(rho))
    y0, y1 = inset.get_ylim()
    assert y0 < 0 < y1  # the zero line, which decides, is in view
    assert not plotting.plot_bisection(hist, zoom=False).child_axes
    # levels spread evenly do not crowd: no inset unless asked for
    even = hist.assign(rho=np.arange(1.0, 11.0), max_observed=np.linspace(-1, 1, 10),
                       status=["certified"] * 5 + ["rejected"] * 5)
    assert not plotting.plot_bisection(even).child_axes
    assert plotting.plot_bisection(even, zoom=True).child_axes
    # without a bracket (nothing certified) there is nothing to magnify
    assert not plotting.plot_bisection(hist.assign(status="rejected"), zoom=True).child_axes
    with pytest.raises(ValueError, match="zoom"):
        plotting.plot_bisection(hist, zoom="yes")


def test_bisection_of_an_unfitted_certifier_says_so():
    from sklearn.exceptions import NotFittedError

    with pytest.raises(NotFittedError):
        plotting.plot_bisection(ROACertifier())


def test_bisection_infinite_bounds_and_errors():
    hist = pd.DataFrame({"rho": [1.0, 2.0, 3.0], "stage": ["lower", "upper", "bisect"],
                         "status": ["certified", "inconclusive", "rejected"],
                         "upper_bound": [-0.5, np.inf, np.nan],
                         "max_observed": [-0.6, -0.1, 0.2]})
    ax = plotting.plot_bisection(hist, annotate=False)
    assert "inconclusive: bound = inf" in legend_labels(ax)
    assert not ax.texts
    with pytest.raises(ValueError, match="history"):
        plotting.plot_bisection(hist.drop(columns="status"))
