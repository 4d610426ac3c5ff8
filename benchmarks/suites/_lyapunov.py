"""Lyapunov solve and dense-case construction: roacert's recursive solver against scipy's
(part ``lyapunov``).

Prints, for each ``n``, the wall time of ``A^T P + P A = -Q`` solved by
:func:`scipy.linalg.solve_continuous_lyapunov` and by roacert's
:func:`roacert.lyapunov._lyapunov_equation.solve_continuous_lyapunov` (the same
Bartels-Stewart method with a recursive blocked triangular stage), alternated
in one run, with the median of the paired ratios, both relative residuals and
the relative difference of the two solutions; then the wall time of
:func:`roacert.ground_truth.linear_quadratic_case` (system, candidate from the
linearization, exact answer), which the scalability and throughput benchmarks
build for every dimension.

A part of the throughput suite::

    python -m benchmarks throughput --parts lyapunov            # n = 500 1000 2000
    python -m benchmarks throughput --parts lyapunov --lyapunov-dims 1000 --lyapunov-repeats 5
    python -m benchmarks throughput --parts lyapunov --lyapunov-dims 5000 --lyapunov-repeats 1
    # (roacert only above --scipy-max, 2000)
"""

import time

import numpy as np
import scipy.linalg

from benchmarks._metrics import emit
from roacert.ground_truth import linear_quadratic_case
from roacert.lyapunov._lyapunov_equation import solve_continuous_lyapunov
from roacert.systems import LinearSystem


def _timed(fn, *args, **kwargs):
    t0 = time.perf_counter()
    out = fn(*args, **kwargs)
    return out, time.perf_counter() - t0


def lyapunov_study(dims, repeats, scipy_max):
    print(f"{'n':>5} {'scipy_s':>8} {'roacert_s':>9} {'speed-up':>8} {'res_scipy':>9} "
          f"{'res_roacert':>11} {'rel_diff':>8} {'case_s':>7}")
    for n in dims:
        M = LinearSystem.random_dense(n, random_state=0).M
        B = np.random.default_rng(0).standard_normal((n, n))
        Q = B @ B.T / n + 0.1 * np.eye(n)
        t_sp, t_rc, ratios = [], [], []
        with_scipy = n <= scipy_max
        for r in range(repeats):
            # alternate the order so that a drift of the machine cancels in the pairs
            order = ("scipy", "roacert") if r % 2 == 0 else ("roacert", "scipy")
            if not with_scipy:
                order = ("roacert",)
            for which in order:
                if which == "scipy":
                    X0, t = _timed(scipy.linalg.solve_continuous_lyapunov, M.T, -Q)
                    t_sp.append(t)
                else:
                    X1, t = _timed(solve_continuous_lyapunov, M.T, -Q)
                    t_rc.append(t)
            if with_scipy:
                ratios.append(t_sp[-1] / t_rc[-1])
        scale = np.linalg.norm(Q)
        res1 = np.linalg.norm(M.T @ X1 + X1 @ M + Q) / scale
        _, t_case = _timed(linear_quadratic_case, n, random_state=0)
        emit(f"lyapunov roacert solve | n={n}", np.median(t_rc), "s")
        emit(f"lyapunov case construction | n={n}", t_case, "s")
        if with_scipy:
            emit(f"lyapunov scipy solve | n={n}", np.median(t_sp), "s")
            emit(f"lyapunov speed-up over scipy | n={n}", np.median(ratios))
        if with_scipy:
            res0 = np.linalg.norm(M.T @ X0 + X0 @ M + Q) / scale
            diff = np.linalg.norm(X1 - X0) / np.linalg.norm(X0)
            cols = (f"{np.median(t_sp):>8.2f} {np.median(t_rc):>9.2f} "
                    f"{np.median(ratios):>7.1f}x {res0:>9.1e}")
        else:
            diff = np.nan
            cols = f"{'-':>8} {np.median(t_rc):>9.2f} {'-':>8} {'-':>9}"
        print(f"{n:>5} {cols} {res1:>11.1e} {diff:>8.1e} {t_case:>7.2f}", flush=True)

