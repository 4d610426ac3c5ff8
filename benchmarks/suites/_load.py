"""Small fits next to a busy machine, and the size where a second thread pays (parts
``load`` and ``threads``).

``load``: the 2-D fit of the README (``ROACertifier(random_state=0).fit`` on the
reversed Van der Pol oscillator with the quadratic candidate of its linearization),
each in a fresh subprocess, quiet and then while a CPU burner (one busy Python loop
per core, started by the benchmark and killed after the fit) keeps every core
busy, in pairs. Two thread settings: ``rule`` (roacert's own choice, one thread
for a problem this small) and ``pool`` (``OMP_NUM_THREADS`` set to the number of
cores, which roacert keeps: every core in the thread pool). The time printed is
``fit_time_`` (the import and set-up of the subprocess excluded); a fit that runs
past ``--load-timeout`` seconds is stopped and printed as ``>timeout``.

``threads``: the time of ``certify_level`` on one and on two torch threads for
problems of growing ``dim`` x chains (the 2-D Van der Pol at its level 2.2, the
rotated separable cubic at half its exact level, the dense linear system at level
1), the fastest of ``--repeats`` runs each (interference on a shared machine only
slows a run down), and the ratio two threads / one: below 1 a second thread pays.

A part of the throughput suite::

    python -m benchmarks throughput --parts load                   # 3 pairs per setting
    python -m benchmarks throughput --parts load --load-repeats 5 --load-settings rule
    python -m benchmarks throughput --parts threads --thread-cases vdp:2:1024 linear:100:1024
"""

import json
import os
import subprocess
import sys
import time

import numpy as np
import torch

from benchmarks._env import child_env
from benchmarks._env import load_text as load
from benchmarks._metrics import emit

FIT_CHILD = """
import json, time
from roacert import ROACertifier
from roacert.lyapunov import QuadraticLyapunov
from roacert.systems import VanDerPol
system = VanDerPol()
V = QuadraticLyapunov.from_linearization(system)
cpu = time.process_time()
cert = ROACertifier(random_state=0).fit(system, V)
print(json.dumps({"fit_s": cert.fit_time_, "cpu_s": time.process_time() - cpu,
                  "rho": cert.certified_rho_}))
"""

BURNER = "while True: pass"


def _fit_in_child(setting, timeout):
    """``fit_time_`` and CPU seconds (all threads) of one fit in a fresh subprocess, and
    its level; ``(inf, nan, nan)`` past ``timeout``."""
    env = child_env()
    for name in ("OMP_NUM_THREADS", "MKL_NUM_THREADS"):
        env.pop(name, None)
    if setting == "pool":
        env["OMP_NUM_THREADS"] = str(os.cpu_count())
    try:
        out = subprocess.run([sys.executable, "-c", FIT_CHILD], capture_output=True,
                             text=True, check=True, env=env, timeout=timeout)
    except subprocess.TimeoutExpired:
        return np.inf, np.nan, np.nan
    row = json.loads(out.stdout.strip().splitlines()[-1])
    return row["fit_s"], row["cpu_s"], row["rho"]


class _Burner:
    """One busy Python loop per core for the duration of the ``with`` block."""

    def __enter__(self):
        self.procs = [subprocess.Popen([sys.executable, "-c", BURNER])
                      for _ in range(os.cpu_count())]
        time.sleep(1.0)  # the loops are running before the fit starts
        return self

    def __exit__(self, *exc):
        for p in self.procs:
            p.kill()
        for p in self.procs:
            p.wait()


def _show(t, timeout):
    return f">{timeout:.0f}" if not np.isfinite(t) else f"{t:.2f}"


def load_study(settings, repeats, timeout):
    print(f"2-D Van der Pol fit (fit_time_, s) quiet and next to {os.cpu_count()} busy "
          f"loops, in pairs; fits past {timeout:.0f} s are stopped")
    print("cpu: CPU seconds of the fit's process (all its threads); the load column is "
          "the machine's, the burner's loops included")
    print(f"{'setting':>7} {'pair':>4} {'quiet_s':>8} {'loaded_s':>8} {'loaded/quiet':>12} "
          f"{'quiet_cpu':>9} {'loaded_cpu':>10} {'rho':>8}  load")
    for setting in settings:
        quiet, loaded = [], []
        for r in range(repeats):
            tq, cq, rho = _fit_in_child(setting, timeout)
            with _Burner():
                tl, cl, _ = _fit_in_child(setting, timeout)
            quiet.append(tq)
            loaded.append(tl)
            print(f"{setting:>7} {r:>4} {_show(tq, timeout):>8} {_show(tl, timeout):>8} "
                  f"{tl / tq:>12.1f} {cq:>9.2f} {cl:>10.2f} {rho:>8.6g}  {load()}",
                  flush=True)
        mq, ml = float(np.median(quiet)), float(np.median(loaded))
        emit(f"2-D fit quiet | {setting}", mq, "s")
        emit(f"2-D fit loaded | {setting}", ml, "s")
        print(f"{setting:>7} median quiet {_show(mq, timeout)} s, loaded "
              f"{_show(ml, timeout)} s, loaded / quiet {ml / mq:.1f}")


def _case(family, n):
    from roacert.ground_truth import linear_quadratic_case, separable_cubic_case
    from roacert.lyapunov import QuadraticLyapunov
    from roacert.systems import VanDerPol

    if family == "vdp":
        system = VanDerPol()
        return system, QuadraticLyapunov.from_linearization(system), 2.2
    if family == "cubic":
        case = separable_cubic_case(n, random_state=0)
        return case.system, case.V, 0.5 * case.rho_star
    case = linear_quadratic_case(n, random_state=0)
    return case.system, case.V, 1.0


def thread_threshold(cases, repeats):
    """Fastest ``certify_level`` time on one and two threads per ``family:dim:chains``."""
    from roacert import LangevinSampler, ROACertifier

    before, saved = torch.get_num_threads(), os.environ.get("OMP_NUM_THREADS")
    print(f"{'case':>7} {'dim':>5} {'chains':>6} {'dim*chains':>10} {'1 thread':>9} "
          f"{'2 threads':>9} {'2/1':>5}  load")
    try:
        for spec in cases:
            family, n, chains = spec.split(":")
            n, chains = int(n), int(chains)
            system, V, rho = _case(family, n)
            best = {}
            for r in range(repeats):
                for threads in (1, 2):
                    # a count the user chose (OMP_NUM_THREADS set): roacert keeps it
                    os.environ["OMP_NUM_THREADS"] = str(threads)
                    torch.set_num_threads(threads)
                    cert = ROACertifier(sampler=LangevinSampler(n_chains=chains),
                                        random_state=r)
                    t0 = time.perf_counter()
                    cert.certify_level(system, V, rho)
                    t = time.perf_counter() - t0
                    best[threads] = min(best.get(threads, np.inf), t)
            ratio = best[2] / best[1]
            emit(f"certify_level 2 threads / 1 | {spec}", ratio)
            print(f"{family:>7} {n:>5} {chains:>6} {n * chains:>10} {best[1]:>9.3f} "
                  f"{best[2]:>9.3f} {ratio:>5.2f}  {load()}", flush=True)
    finally:
        if saved is None:
            os.environ.pop("OMP_NUM_THREADS", None)
        else:
            os.environ["OMP_NUM_THREADS"] = saved
        torch.set_num_threads(before)
