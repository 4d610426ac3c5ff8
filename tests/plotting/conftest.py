"""Figures close after each test; fits and tail samples shared by the figure tests."""

import matplotlib

matplotlib.use("Agg")

import matplotlib.pyplot as plt  # noqa: E402
import pytest  # noqa: E402
from fast_settings import FAST_FIGURE_SAMPLER  # noqa: E402

from roacert import BisectionSearch, GEVTailEstimator, LangevinSampler, ROACertifier  # noqa: E402
from roacert.ground_truth import separable_cubic_case  # noqa: E402
from roacert.lyapunov import QuadraticLyapunov  # noqa: E402
from roacert.tail import gev_rvs  # noqa: E402


@pytest.fixture(autouse=True)
def _close_figures():
    yield
    plt.close("all")


@pytest.fixture(scope="module")
def maxima():
    return gev_rvs(-0.5, 0.0, 1.0, size=60, random_state=0)


@pytest.fixture(scope="module")
def est(maxima):
    return GEVTailEstimator(random_state=0, n_gof_bootstrap=49).fit(maxima)


@pytest.fixture(scope="module")
def vdp_cert(vdp):
    V = QuadraticLyapunov.from_linearization(vdp)
    cert = ROACertifier(sampler=LangevinSampler(**FAST_FIGURE_SAMPLER),
                        search=BisectionSearch(rho_low=1.0, rho_high=4.0, rtol=0.1),
                        random_state=0)
    return cert.fit(vdp, V), V


@pytest.fixture(scope="module")
def cubic_cert():
    case = separable_cubic_case(4, random_state=0)
    cert = ROACertifier(sampler=LangevinSampler(**FAST_FIGURE_SAMPLER),
                        search=BisectionSearch(rho_low=0.5, rtol=0.1), random_state=0)
    return cert.fit(case.system, case.V), case
