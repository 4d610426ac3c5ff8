"""A supremum of ``Vdot / V`` reached at the origin is certified, not left inconclusive.

The inverted pendulum (m = 0.15, l = 0.5, b = 0.1, g = 9.81) under unsaturated LQR
(Q = I, R = 1) with the quadratic candidate of its closed-loop linearization has
``Vdot / V`` largest at its limit at the origin, ``core_rate``: chains climb to the
core's edge, where the monitored quantity varies with the direction on the scale of
the distance to the origin. A dither of the region's size there lowered the chains'
results by a first-order amount, so the bound fell below a value the chains had seen
and 6 of 20 seeded levels (16 and 3000, seeds 0-9) came back inconclusive; the two
cases below are among them. With the dither scaled by that distance all 20 are
certified.
"""

import numpy as np
import pytest

from roacert import ROACertifier
from roacert.lyapunov import QuadraticLyapunov
from roacert.systems import ClosedLoop, InvertedPendulum, LinearFeedback, linearize_plant, lqr


@pytest.fixture(scope="module")
def pendulum_lqr():
    pendulum = InvertedPendulum()
    A, B = linearize_plant(pendulum.plant, 2, 1)
    K = lqr(A, B, np.eye(2), np.eye(1))
    system = ClosedLoop(pendulum.plant, LinearFeedback(K), dim=2)
    return system, QuadraticLyapunov.from_linearization(system)


@pytest.mark.parametrize("rho, seed", [(16.0, 3), (3000.0, 2)])
def test_levels_whose_supremum_is_the_limit_at_the_origin_are_certified(
        pendulum_lqr, one_torch_thread, rho, seed):
    system, V = pendulum_lqr
    res = ROACertifier(random_state=0).certify_level(system, V, rho, random_state=seed)
    assert res.status == "certified", res.reason
    assert res.upper_bound < 0
