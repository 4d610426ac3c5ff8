"""Van der Pol tightness: certified level and share of the true ROA per candidate (paper Fig. 2).

For the reversed Van der Pol oscillator (mu = 1) every row gives, for one Lyapunov
candidate and one certifier, the certified level, the share kappa of the true ROA
area covered by ``{V <= level}``, the wall time, and the *exact* level of that
candidate (dense polar grid, :func:`roacert.lyapunov.exact_level_2d`) with its
share, so that statistical tightness (certified / exact level) is visible apart
from candidate quality (exact share). The true area is recomputed from the
integrated limit cycle.

Candidates: the linearization quadratic; SOS V-lambda alternation of degree 6 and
8 (``roacert.baselines.sos``, degree 8 started from degree 6; certified by the SOS
program itself, by Drake where it runs, and by roacert); the paper's Dict-Gram
hinge training; roacert's level training of Dict-Gram. dReal is tried once (import) and reported.

Usage::

    python -m benchmarks tightness                 # all rows (~5-10 min on 2 busy cores)
    python -m benchmarks tightness --quick         # quadratic and SOS degree 6, no Drake
    python -m benchmarks tightness --no-drake --out benchmarks/results
    python -m benchmarks tightness --render a.csv b.csv   # Markdown of stored rows

Writes ``tightness.csv``, ``tightness.md`` and ``tightness.png`` under ``--out``
(names with ``--tag``'s suffix).
"""

import os
import subprocess
import sys
import time

import numpy as np
import pandas as pd
import torch

from benchmarks._env import load_text
from benchmarks._metrics import emit
from roacert import BisectionSearch, ROACertifier
from roacert.lyapunov import DictGramLyapunov, QuadraticLyapunov, exact_level_2d
from roacert.systems import VanDerPol

QUICK = dict(only=["quadratic", "SOS deg 6"], sos_degrees=[6], no_drake=True)


def level_area(V, rho, r_max=4.0, n_r=2000, n_theta=2000):
    """Area of the origin's (star-shaped) component of ``{V <= rho}``, polar grid."""
    r = np.linspace(r_max / n_r, r_max, n_r)
    t = np.linspace(0.0, 2.0 * np.pi, n_theta, endpoint=False)
    R, T = np.meshgrid(r, t)
    X = torch.as_tensor(np.stack((R * np.cos(T), R * np.sin(T)), -1).reshape(-1, 2))
    with torch.no_grad():
        v = V(X).numpy().reshape(R.shape)
    above = v >= rho
    j = np.where(above.any(axis=1), np.argmax(above, axis=1), n_r - 1)
    rows = np.arange(n_theta)
    r_hi, v_hi = r[j], v[rows, j]
    r_lo = np.where(j > 0, r[np.maximum(j - 1, 0)], 0.0)
    v_lo = np.where(j > 0, v[rows, np.maximum(j - 1, 0)], 0.0)
    w = np.clip((rho - v_lo) / np.where(v_hi > v_lo, v_hi - v_lo, 1.0), 0.0, 1.0)
    rc = r_lo + w * (r_hi - r_lo)
    return float(np.pi * np.mean(rc**2))


def roacert_fit(system, V, seed, rtol):
    cert = ROACertifier(search=BisectionSearch(rtol=rtol), random_state=seed)
    t0 = time.perf_counter()
    cert.fit(system, V)
    return cert.certified_rho_, time.perf_counter() - t0


def dreal_status():
    out = subprocess.run([sys.executable, "-c", "import dreal"], capture_output=True,
                         text=True, timeout=120)
    if out.returncode == 0:
        return "imports (not used: no dReal ROA formulation here)"
    lines = (out.stderr or out.stdout).strip().splitlines()
    return lines[-1] if lines else f"exit code {out.returncode}"


def to_markdown(rows):
    """Markdown table of the benchmark rows (list of dicts or DataFrame records)."""
    def fmt(x, spec, pct=False):
        if x is None or not np.isfinite(x):
            return "—"
        return format(100 * x, spec) + "%" if pct else format(x, spec)

    md = ["| candidate | certifier | level | share κ | time (s) | exact level | exact share "
          "| level / exact | note |", "|---|---|---|---|---|---|---|---|---|"]
    for r in rows:
        md.append(f"| {r['candidate']} | {r['certifier']} | {fmt(r['level'], '.6g')} | "
                  f"{fmt(r['share'], '.2f', True)} | {fmt(r['time_s'], '.1f')} | "
                  f"{fmt(r['exact_level'], '.6g')} | {fmt(r['exact_share'], '.2f', True)} | "
                  f"{fmt(r['level_vs_exact'], '.2f', True)} | {r['note']} |")
    return "\n".join(md)


def add_arguments(ap):
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--rtol", type=float, default=0.002,
                    help="relative width at which roacert's bisection stops")
    ap.add_argument("--no-drake", action="store_true")
    ap.add_argument("--drake-timeout", type=float, default=120.0)
    ap.add_argument("--sos-degrees", type=int, nargs="+", default=[6, 8])
    ap.add_argument("--only", nargs="+", default=None, metavar="NAME",
                    help="certify only the candidates whose name starts with one of these "
                         "(e.g. 'SOS deg 8'); the others are still synthesised if needed")
    ap.add_argument("--render", nargs="+", metavar="CSV", default=None,
                    help="only print the Markdown table of these CSV files (concatenated)")


def run(args):
    if args.render:
        df = pd.concat([pd.read_csv(f, keep_default_na=False, na_values=[""])
                        for f in args.render])
        print(to_markdown(df.to_dict("records")))
        return
    system = VanDerPol()
    t0 = time.perf_counter()
    true_area = system.roa_area()
    cycle = system.limit_cycle(2000)
    print(f"Van der Pol tightness: true ROA area {true_area:.5f} (limit cycle, "
          f"{time.perf_counter() - t0:.1f} s)")

    rows, curves = [], {}

    def add(candidate, certifier, V, rho, wall, exact, note=""):
        share = level_area(V, rho) / true_area if np.isfinite(rho) and rho > 0 else np.nan
        rows.append(dict(candidate=candidate, certifier=certifier, level=rho,
                         share=share, time_s=wall, exact_level=exact[0],
                         exact_share=exact[1] / true_area,
                         level_vs_exact=rho / exact[0] if np.isfinite(rho) else np.nan,
                         note=note))
        key = f"{candidate} | {certifier}"
        emit(f"level / exact | {key}", rows[-1]["level_vs_exact"])
        emit(f"share | {key}", share)
        emit(f"time | {key}", wall, "s")
        print(f"  {candidate:<22} {certifier:<16} level={rho:<10.6g} share={share:.4f} "
              f"exact={exact[0]:.6g} ({exact[1] / true_area:.4f}) {wall:.1f}s {note}",
              flush=True)

    cands = []
    # 1. Linearization quadratic.
    V = QuadraticLyapunov.from_linearization(system)
    cands.append(("quadratic (lin.)", V, 0.0, "Lyapunov equation"))
    # 2. SOS alternation.
    try:
        from roacert.baselines.sos import SOSRegionOfAttraction, _require_cvxpy, sos_level

        _require_cvxpy()  # the solver stack, imported only when a program is solved
        have_sos = True
    except ImportError as exc:  # pragma: no cover
        have_sos = False
        print(f"  SOS skipped: {exc}")
    sos_results = {}
    if have_sos:
        prev = None  # each degree starts from the previous degree's candidate
        for deg in sorted(args.sos_degrees):
            t1 = time.perf_counter()
            est = SOSRegionOfAttraction(degree=deg, init=None if prev is None else prev[0].V_,
                                        random_state=args.seed).fit(system)
            wall = time.perf_counter() - t1 + (0.0 if prev is None else prev[1])
            solver = est.solve_time_ + (0.0 if prev is None else prev[0].solve_time_)
            sos_results[deg] = (est, wall)
            start = "" if prev is None else f", from deg {prev[0].degree}"
            cands.append((f"SOS deg {deg}", est.V_, wall,
                          f"synthesis {wall:.1f}s (solver {solver:.1f}s){start}"))
            prev = (est, wall)

    def wanted(name):
        return args.only is None or any(name.startswith(o) for o in args.only)

    # 3. Dict-Gram, paper's hinge training.
    if wanted("Dict-Gram hinge (paper)"):
        t1 = time.perf_counter()
        V = DictGramLyapunov(objective="hinge", degree=2, random_state=args.seed).fit(system)
        cands.append(("Dict-Gram hinge (paper)", V, time.perf_counter() - t1,
                      "degree 2 (V deg 4)"))
    # 4. Dict-Gram, level training (roacert's own).
    if wanted("Dict-Gram level (ours)"):
        t1 = time.perf_counter()
        V = DictGramLyapunov(objective="level", degree=3, n_iter=3000, n_samples=10000,
                             random_state=args.seed).fit(system)
        cands.append(("Dict-Gram level (ours)", V, time.perf_counter() - t1,
                      "degree 3 (V deg 6)"))

    if not args.no_drake:
        from roacert.baselines.drake import drake_available, drake_level
        drake_ok, drake_reason = drake_available()
    if args.only:
        cands = [c for c in cands if any(c[0].startswith(o) for o in args.only)]
    for name, V, synth_s, note in cands:
        exact = exact_level_2d(system, V)
        curves[name] = (V, exact[0])
        if name.startswith("SOS") and have_sos:
            est, wall = sos_results[int(name.split()[-1])]
            add(name, "SOS (own)", V, est.rho_, wall, exact, note)
        if not args.no_drake and (name.startswith("SOS") or name.startswith("quadratic")):
            if drake_ok:
                res = drake_level(system, V, timeout=args.drake_timeout)
                add(name, "Drake", V, res["rho"], res["wall_time"], exact,
                    "solver {:.1f}s".format(res["solve_time"]) if res["ok"]
                    else res["reason"])
            else:
                add(name, "Drake", V, np.nan, np.nan, exact, drake_reason)
        if name.startswith("quadratic") and have_sos:
            r = sos_level(system, V)
            add(name, "SOS (own)", V, r.rho, r.total_time, exact, "fixed-V rho-trick SDP")
        rho, wall = roacert_fit(system, V, args.seed, args.rtol)
        add(name, "roacert", V, rho, wall, exact,
            note if name.startswith("SOS") or not synth_s
            else f"{note}; +{synth_s:.1f}s synthesis")
    if args.only is None:
        rows.append(dict(candidate="any", certifier="dReal", level=np.nan, share=np.nan,
                         time_s=np.nan, exact_level=np.nan, exact_share=np.nan,
                         level_vs_exact=np.nan, note=f"does not import: {dreal_status()}"))

    df = pd.DataFrame(rows)
    df.to_csv(os.path.join(args.out, f"tightness{args.tag}.csv"), index=False)
    text = to_markdown(rows)

    with open(os.path.join(args.out, f"tightness{args.tag}.md"), "w") as fh:
        fh.write(text + "\n")
    print()
    print(text)
    print(f"\ntrue ROA area {true_area:.5f}; {load_text()}; total "
          f"{time.perf_counter() - t0:.0f} s")

    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(6.5, 6))
    ax.fill(cycle[:, 0], cycle[:, 1], color="0.88", label=f"true ROA ({true_area:.3f})")
    ax.plot(cycle[:, 0], cycle[:, 1], color="k", lw=1)
    g = np.linspace(-3.2, 3.2, 500)
    GX, GY = np.meshgrid(g, g)
    pts = torch.as_tensor(np.stack((GX.ravel(), GY.ravel()), -1))
    colors = plt.rcParams["axes.prop_cycle"].by_key()["color"]
    cert = {r["candidate"]: r for r in rows if r["certifier"] == "roacert"}
    for k, (name, (V, _)) in enumerate(curves.items()):
        with torch.no_grad():
            vals = V(pts).numpy().reshape(GX.shape)
        r = cert[name]
        ax.contour(GX, GY, vals, levels=[r["level"]], colors=[colors[k % len(colors)]])
        ax.plot([], [], color=colors[k % len(colors)],
                label=f"{name}: κ = {100 * r['share']:.1f}%")
    ax.set_xlim(-3.2, 3.2)
    ax.set_ylim(-3.2, 3.2)
    ax.set_aspect("equal")
    ax.set_xlabel("$x_1$")
    ax.set_ylabel("$x_2$")
    ax.set_title("Reversed Van der Pol: roacert-certified level sets")
    ax.legend(loc="lower left", fontsize=8)
    fig.tight_layout()
    path = os.path.join(args.out, f"tightness{args.tag}.png")
    fig.savefig(path, dpi=130)
    print(f"figure: {path}")

