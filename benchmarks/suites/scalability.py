"""Scalability: certification time vs dimension N, each pipeline, each task in its own subprocess.

Paper Table I on the dense linear benchmark (``linear_quadratic_case(N)``: dense
non-normal Hurwitz ``M``, quadratic ``V`` from ``M^T P + P M = -Q`` with a random
``Q``), plus a dense *nonlinear* family with known answer
(``separable_cubic_case(N)``: rotated separable cubic, ``V = |x|^2``, exact level
``rho_star = min a_i / b_i``).

Pipelines:

* ``roacert64`` / ``roacert32``: :class:`roacert.ROACertifier` at confidence 0.9999
  with ``LangevinSampler(dtype="float64" | "float32")``; linear rows search the
  bracket ``[0.5, 1]`` (every level is certified, so the answer is 1) and report
  the certificate's upper bound of ``sup Vdot/V`` against the exact value
  ``lambda_max(M^T P + P M, P)``; nonlinear rows run the default bisection and
  report the certified level against ``rho_star``.
* ``sos``: :func:`roacert.baselines.sos.sos_level` (the same rho-trick SDP as for
  Van der Pol; ``rho <= 1`` for linear rows, where every level is certified).
* ``drake``: Drake's ``RegionOfAttraction`` on the same candidate, where it runs.

Each (pipeline, N) task runs in a fresh subprocess under ``--budget`` seconds, so a
hang, an abort or an out-of-memory kill is contained; a pipeline stops growing N
after its first failure. The table gives the largest N certified within budget.
Its "time" is the certification alone (``fit``, or the SOS/Drake call); building the
case (system, candidate and exact answer) is timed apart ("case"); the budget covers
the whole subprocess, both included. "peak RSS" is the task process's peak resident
memory.

Usage::

    python -m benchmarks scalability       # full: N up to 2000, 10 min budget per task
    python -m benchmarks scalability --quick   # N = 2 and 5 (cubic 2), roacert64 and SOS
    python -m benchmarks scalability --dims 2 5 10 20 50 100 200 --budget 180
    python -m benchmarks scalability --pipelines roacert64 sos --cubic-dims 10 50

Writes ``scalability.csv``, ``scalability.md``, ``scalability.png`` and
``scalability_levels.csv`` (every level a roacert task tried: stage, status, bound,
largest value seen, time) under ``--out`` (names with ``--tag``'s suffix).
"""

import argparse
import json
import math
import os
import resource
import signal
import subprocess
import sys
import time

import numpy as np

from benchmarks._env import child_env
from benchmarks._metrics import emit

QUICK = dict(dims=[2, 5], cubic_dims=[2], pipelines=["roacert64", "sos"],
             cubic_pipelines=["roacert64"], budget=120.0)

LINEAR_PIPELINES = ["roacert64", "roacert32", "sos", "drake"]
CUBIC_PIPELINES = ["roacert64", "sos", "drake"]
# SOS tasks whose dense PSD-cone KKT block would exceed this are not attempted
# (the benchmark machine has 23 GB shared by several users).
SOS_MEMORY_GB = 2.0


# --------------------------------------------------------------------------- one task
def run_task(family, pipeline, n, seed):
    """Run one task in this process; return a JSON-able dict."""
    import torch

    from roacert import BisectionSearch, LangevinSampler, ROACertifier
    from roacert.ground_truth import linear_quadratic_case, separable_cubic_case

    t_setup = time.perf_counter()
    if family == "linear":
        case = linear_quadratic_case(n, random_state=seed)
        exact_level = np.inf
    else:
        case = separable_cubic_case(n, random_state=seed)
        exact_level = case.rho_star
    setup_s = time.perf_counter() - t_setup
    out = dict(family=family, pipeline=pipeline, N=n, seed=seed, setup_s=setup_s,
               threads=torch.get_num_threads())
    t0 = time.perf_counter()
    if pipeline.startswith("roacert"):
        dtype = "float32" if pipeline == "roacert32" else "float64"
        search = (BisectionSearch(rho_low=0.5, rho_high=1.0) if family == "linear"
                  else BisectionSearch())
        cert = ROACertifier(sampler=LangevinSampler(dtype=dtype), search=search,
                            confidence=0.9999, random_state=seed)
        cert.fit(case.system, case.V)
        rho = cert.certified_rho_
        res = cert.certificate_
        # the chains' own bound: the reported one is raised to the limit at the
        # origin, which on a linear system is the exact supremum and hides a miss
        bound = res.upper_bound_chains if res is not None else np.nan
        exact_sup = case.exact("sublevel", rho if rho > 0 else 1.0)
        # a level above the exact one is a false certificate, never a success
        sound = rho <= exact_level * (1 + 1e-9)  # exact_level is inf for linear rows
        out.update(level=rho, bound=bound, exact_sup=exact_sup,
                   certified=bool(rho > 0 and sound), false_certificate=bool(
                       rho > 0 and not sound),
                   core_floor=bool(res.tail.get("core_floor")) if res is not None else None,
                   bound_valid=bool(bound >= exact_sup) if res is not None else None,
                   levels=len(cert.history_),
                   history=cert.history_[["rho", "stage", "status", "upper_bound",
                                          "max_observed", "time_s"]].to_dict("records"))
    elif pipeline == "sos":
        from roacert.baselines.sos import sos_level

        # Gram basis: monomials of degree 1..k, k = 2 (linear) or 3 (cubic rows).
        k = 2 if family == "linear" else 3
        m = math.comb(n + k, k) - 1
        kkt_gb = 8.0 * (m * (m + 1) / 2) ** 2 / 2**30
        if kkt_gb > SOS_MEMORY_GB:
            raise MemoryError(
                f"Gram matrix {m}x{m}: the interior-point KKT block of its PSD cone is "
                f"dense, ~{kkt_gb:.3g} GB > {SOS_MEMORY_GB} GB; not attempted")
        r = sos_level(case.system, case.V, rho_max=1.0 if family == "linear" else None)
        # Linear rows: every level is certified, so success means reaching the cap.
        ok = r.rho >= 1.0 - 1e-6 if family == "linear" else r.rho > 0
        out.update(level=r.rho, certified=bool(ok), gram_size=r.gram_size,
                   solve_s=r.solve_time)
    elif pipeline == "drake":
        from roacert.baselines.drake import drake_level

        r = drake_level(case.system, case.V, timeout=1e6)
        if not r["ok"]:
            raise RuntimeError(r["reason"])
        out.update(level=r["rho"], certified=bool(r["rho"] > 0), solve_s=r["solve_time"])
    else:
        raise ValueError(pipeline)
    out["time_s"] = time.perf_counter() - t0
    out["exact_level"] = exact_level
    # peak resident memory of the task's process (case, fit and all), Linux: KiB
    out["peak_rss_mb"] = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    return out


def launch(family, pipeline, n, seed, budget):
    """Run one task in a subprocess under ``budget`` seconds."""
    cmd = [sys.executable, "-m", "benchmarks.suites.scalability", "--task", family, pipeline,
           str(n), str(seed)]
    t0 = time.perf_counter()
    base = dict(family=family, pipeline=pipeline, N=n, seed=seed)
    # Its own process group (start_new_session), so that a timeout kills the
    # task's children too (Drake).
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            start_new_session=True, env=child_env())
    try:
        stdout, stderr = proc.communicate(timeout=budget)
    except subprocess.TimeoutExpired:
        os.killpg(proc.pid, signal.SIGKILL)
        proc.communicate()
        return dict(base, certified=False, time_s=time.perf_counter() - t0,
                    status=f"over budget ({budget:.0f} s)")
    wall = time.perf_counter() - t0
    if proc.returncode != 0:
        lines = (stderr or stdout).strip().splitlines()
        reason = lines[-1][:160] if lines else f"exit {proc.returncode}"
        if proc.returncode < 0:
            reason = f"killed by signal {-proc.returncode}"
        return dict(base, certified=False, time_s=wall, status=f"failed: {reason}")
    res = json.loads(stdout.strip().splitlines()[-1])
    res["wall_s"] = wall
    res["status"] = ("FALSE certificate" if res.get("false_certificate") else
                     "certified" if res.get("certified") else "not certified")
    return res


# --------------------------------------------------------------------------- driver
def fmt(x, spec):
    if x is None or (isinstance(x, float) and not np.isfinite(x)):
        return "—"
    return format(x, spec)


def add_arguments(ap):
    ap.add_argument("--dims", type=int, nargs="+",
                    default=[2, 5, 10, 20, 50, 100, 200, 500, 1000, 2000])
    ap.add_argument("--cubic-dims", type=int, nargs="+", default=[2, 10, 50, 100, 200, 500])
    ap.add_argument("--budget", type=float, default=600.0, help="seconds per task")
    ap.add_argument("--pipelines", nargs="+", default=LINEAR_PIPELINES)
    ap.add_argument("--cubic-pipelines", nargs="+", default=CUBIC_PIPELINES)
    ap.add_argument("--seed", type=int, default=0)


def run(args):
    import pandas as pd
    import torch

    print(f"scalability: budget {args.budget:.0f} s/task | cuda {torch.cuda.is_available()}",
          flush=True)
    rows, level_rows = [], []
    for family, pipelines, dims in (("linear", args.pipelines, args.dims),
                                    ("cubic", args.cubic_pipelines, args.cubic_dims)):
        for pipeline in pipelines:
            for n in sorted(dims):
                r = launch(family, pipeline, n, args.seed, args.budget)
                r["load1"] = os.getloadavg()[0]
                for k, level in enumerate(r.pop("history", []), start=1):
                    level_rows.append(dict(family=family, pipeline=pipeline, N=n, k=k,
                                           **level))
                rows.append(r)
                key = f"{family} {pipeline} N={n}"
                emit(f"time | {key}", r.get("time_s"), "s")
                emit(f"case time | {key}", r.get("setup_s"), "s")
                emit(f"level | {key}", r.get("level"))
                emit(f"certified | {key}", float(r["status"] == "certified"))
                if "peak_rss_mb" in r:
                    emit(f"peak RSS | {key}", r["peak_rss_mb"], "MB")
                print(f"  {family:<6} {pipeline:<9} N={n:<5} {r['status']:<28} "
                      f"time={fmt(r.get('time_s'), '.1f')}s level={fmt(r.get('level'), '.6g')} "
                      f"bound={fmt(r.get('bound'), '.6g')} exact_sup="
                      f"{fmt(r.get('exact_sup'), '.6g')} exact_level="
                      f"{fmt(r.get('exact_level'), '.6g')} load={r['load1']:.1f}", flush=True)
                if r["status"] != "certified":
                    break
    df = pd.DataFrame(rows)
    df.to_csv(os.path.join(args.out, f"scalability{args.tag}.csv"), index=False)
    # every level a roacert task tried, in order, with its stage, status and time
    pd.DataFrame(level_rows).to_csv(
        os.path.join(args.out, f"scalability{args.tag}_levels.csv"), index=False)

    lines = ["| family | pipeline | N | status | time (s) | case (s) | level | exact level | "
             "bound sup Vdot/V | exact sup Vdot/V | peak RSS (MB) | load |",
             "|---|---|---|---|---|---|---|---|---|---|---|---|"]
    for r in rows:
        lines.append(
            f"| {r['family']} | {r['pipeline']} | {r['N']} | {r['status']} | "
            f"{fmt(r.get('time_s'), '.1f')} | {fmt(r.get('setup_s'), '.1f')} | "
            f"{fmt(r.get('level'), '.6g')} | "
            f"{fmt(r.get('exact_level'), '.6g')} | {fmt(r.get('bound'), '.5g')} | "
            f"{fmt(r.get('exact_sup'), '.5g')} | {fmt(r.get('peak_rss_mb'), '.0f')} | "
            f"{r['load1']:.1f} |")
    lines += ["", "| family | pipeline | largest N certified within budget |", "|---|---|---|"]
    for family in ("linear", "cubic"):
        for pipeline in df.loc[df.family == family, "pipeline"].unique():
            sub = df[(df.family == family) & (df.pipeline == pipeline)
                     & (df.status == "certified")]
            best = int(sub.N.max()) if len(sub) else None
            tried = int(df[(df.family == family) & (df.pipeline == pipeline)].N.max())
            lines.append(f"| {family} | {pipeline} | {best if best else 'none'} "
                         f"(largest tried {tried}) |")
    text = "\n".join(lines)
    with open(os.path.join(args.out, f"scalability{args.tag}.md"), "w") as fh:
        fh.write(text + "\n")
    print()
    print(text)

    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(6.5, 4.5))
    for (family, pipeline), sub in df.groupby(["family", "pipeline"], sort=False):
        ok = sub[sub.status == "certified"]
        if len(ok):
            ax.loglog(ok.N, ok.time_s, marker="o" if family == "linear" else "s",
                      ls="-" if family == "linear" else "--", label=f"{pipeline} ({family})")
    ax.axhline(args.budget, color="0.5", ls=":", label=f"budget {args.budget:.0f} s")
    ax.set_xlabel("dimension N")
    ax.set_ylabel("time to certify (s)")
    ax.set_title("Scalability (2 shared CPU cores)")
    ax.legend(fontsize=8)
    fig.tight_layout()
    path = os.path.join(args.out, f"scalability{args.tag}.png")
    fig.savefig(path, dpi=130)
    print(f"figure: {path}")


def _task_main(argv=None):
    """One task, in the subprocess :func:`launch` starts: its result as a JSON line."""
    ap = argparse.ArgumentParser()
    ap.add_argument("--task", nargs=4, metavar=("FAMILY", "PIPELINE", "N", "SEED"),
                    required=True)
    family, pipeline, n, seed = ap.parse_args(argv).task
    print(json.dumps(run_task(family, pipeline, int(n), int(seed)), default=float))


if __name__ == "__main__":
    _task_main()
