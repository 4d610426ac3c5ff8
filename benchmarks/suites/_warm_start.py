"""Warm starts between search levels: fit time and certified level, off against on (part
``warm-start``).

Runs ``ROACertifier(warm_start=False | True).fit`` over a few seeds on cases with a
known exact level and prints, per run, the certified level over the exact one,
the number of levels tried and the wall time, then the medians.

A part of the throughput suite::

    python -m benchmarks throughput --parts warm-start            # vdp and cubic-100-s0
    python -m benchmarks throughput --parts warm-start --warm-cases cubic-10-s0 --warm-seeds 5
"""

import time

import numpy as np

from benchmarks._metrics import emit
from benchmarks.suites.audit import RHO_VDP
from roacert import ROACertifier
from roacert.ground_truth import separable_cubic_case
from roacert.lyapunov import QuadraticLyapunov
from roacert.systems import VanDerPol


def make_case(name):
    if name == "vdp":
        system = VanDerPol()
        return system, QuadraticLyapunov.from_linearization(system), RHO_VDP
    kind, n, seed = name.split("-")
    if kind != "cubic":
        raise ValueError(name)
    case = separable_cubic_case(int(n), random_state=int(seed[1:]))
    return case.system, case.V, case.rho_star


def warm_start_study(cases, seeds, confidence):
    print(f"{'case':<14} {'warm':>5} {'seed':>4} {'level/exact':>11} {'levels':>6} {'fit_s':>6}")
    for name in cases:
        system, V, exact = make_case(name)
        for warm in (False, True):
            shares, times = [], []
            for seed in range(seeds):
                t0 = time.perf_counter()
                cert = ROACertifier(warm_start=warm, confidence=confidence,
                                    random_state=seed).fit(system, V)
                times.append(time.perf_counter() - t0)
                shares.append(cert.certified_rho_ / exact)
                print(f"{name:<14} {str(warm):>5} {seed:>4} {shares[-1]:>11.4f} "
                      f"{len(cert.results_):>6} {times[-1]:>6.1f}", flush=True)
            emit(f"warm-start level / exact | {name} warm={warm}", np.median(shares))
            emit(f"warm-start fit time | {name} warm={warm}", np.median(times), "s")
            print(f"{name:<14} {str(warm):>5} median {np.median(shares):.4f} "
                  f"{np.median(times):.1f} s")

