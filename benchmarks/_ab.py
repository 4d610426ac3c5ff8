"""A/B mode: one suite on two git refs, interleaved runs, per-metric medians and ratio B/A.

Timings on a shared machine drift by tens of percent between runs, so the two
versions are run alternately (A B, B A, A B, ...), each run in a fresh subprocess,
and every figure is reported as the median over its runs for A and for B, with the
ratio of the medians and the median of the paired ratios ``B_i / A_i`` (the
runs of a pair ran back to back, under the same load).

Each ref is checked out into a temporary worktree (``git worktree add --detach``;
the ref ``.`` is the current checkout with its uncommitted changes). Both versions
run the benchmark code of the current checkout (a copy of its ``benchmarks/``), so
the two sides differ only in ``roacert``; the figures compared are those the suite
emits to its metrics file.

Usage::

    python -m benchmarks ab REF_A REF_B SUITE [--repeats N] [--out DIR] [--keep]
                            [suite options] [-- suite options]

Options the A/B mode does not know go to the suite; after ``--`` everything does
(e.g. the throughput suite's own ``--repeats``). For instance::

    python -m benchmarks ab main HEAD throughput --repeats 4 --parts fit --fit-dims 500
    python -m benchmarks ab main . throughput --parts throughput --dims 500 \\
        --chains 4096 --dtypes float32 --autograd-dims
    python -m benchmarks ab v0.1 HEAD throughput --parts setup --setup-dims 2000

It prints one line per run, then the table, which it also writes to
``DIR/ab_SUITE.log`` (default ``benchmarks/output``).
"""

import argparse
import os
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from benchmarks import _metrics
from benchmarks._env import bench_root, format_header
from benchmarks._runner import DEFAULT_OUT
from benchmarks.suites import SUITES


def _git(cwd, *args):
    return subprocess.run(["git", "-C", str(cwd), *args], capture_output=True, text=True,
                          check=True).stdout.strip()


def _split(argv):
    """``(ab_args, suite_argv)``: the A/B mode's own options, the rest for the suite."""
    ap = argparse.ArgumentParser(prog="python -m benchmarks ab", description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("ref_a")
    ap.add_argument("ref_b")
    ap.add_argument("suite", choices=SUITES)
    ap.add_argument("--repeats", type=int, default=3, help="runs of each ref (default 3)")
    ap.add_argument("--out", default=DEFAULT_OUT,
                    help="folder of the table ab_SUITE.log (default: benchmarks/output)")
    ap.add_argument("--keep", action="store_true",
                    help="keep the temporary worktrees and the runs' outputs")
    verbatim = []
    if "--" in argv:
        k = argv.index("--")
        argv, verbatim = argv[:k], argv[k + 1:]
    head, rest = argv[:3], argv[3:]
    args, unknown = ap.parse_known_args(head + rest)
    return args, unknown + verbatim


def summarize(runs):
    """Table rows ``(metric, unit, median A, median B, B/A, paired B/A, runs)``.

    ``runs`` maps ``"A"`` and ``"B"`` to lists (one per repeat) of metric records.
    """
    order, unit = [], {}
    values = {"A": {}, "B": {}}
    for label in ("A", "B"):
        for rep, records in enumerate(runs[label]):
            for r in records:
                if r["metric"] not in unit:
                    order.append(r["metric"])
                    unit[r["metric"]] = r["unit"]
                # a metric emitted twice in one run: its last value
                values[label].setdefault(r["metric"], {})[rep] = r["value"]
    rows = []
    for name in order:
        a, b = values["A"].get(name, {}), values["B"].get(name, {})
        va = [v for v in a.values() if v is not None]
        vb = [v for v in b.values() if v is not None]
        ma = float(np.median(va)) if va else np.nan
        mb = float(np.median(vb)) if vb else np.nan
        pairs = [b[k] / a[k] for k in a.keys() & b.keys()
                 if a[k] is not None and b[k] is not None and a[k] != 0]
        rows.append((name, unit[name], ma, mb, mb / ma if ma else np.nan,
                     float(np.median(pairs)) if pairs else np.nan, min(len(va), len(vb))))
    return rows


def format_table(rows):
    width = max([len("metric")] + [len(r[0]) for r in rows])
    lines = [f"{'metric':<{width}} {'unit':>8} {'median A':>12} {'median B':>12} "
             f"{'B/A':>7} {'paired':>7} {'runs':>4}"]
    for name, unit, ma, mb, ratio, paired, n in rows:
        lines.append(f"{name:<{width}} {unit:>8} {ma:>12.6g} {mb:>12.6g} {ratio:>7.3f} "
                     f"{paired:>7.3f} {n:>4}")
    return "\n".join(lines)


def main(argv):
    args, suite_argv = _split(list(argv))
    repo = Path(_git(bench_root(), "rev-parse", "--show-toplevel"))
    tmp = Path(tempfile.mkdtemp(prefix="roacert-ab-"))
    code = tmp / "code"
    shutil.copytree(bench_root() / "benchmarks", code / "benchmarks",
                    ignore=shutil.ignore_patterns("results", "output", "__pycache__"))
    trees, refs, added = {}, {}, []
    out = Path(os.path.abspath(args.out))
    out.mkdir(parents=True, exist_ok=True)
    try:
        for label, ref in (("A", args.ref_a), ("B", args.ref_b)):
            if ref == ".":
                head = _git(repo, "rev-parse", "HEAD")[:12]
                dirty = _git(repo, "status", "--porcelain", "--untracked-files=no")
                trees[label] = repo
                refs[label] = f". ({head}{' and uncommitted changes' if dirty else ''})"
                continue
            sha = _git(repo, "rev-parse", "--verify", f"{ref}^{{commit}}")
            trees[label] = tmp / label
            _git(repo, "worktree", "add", "--detach", str(trees[label]), sha)
            added.append(trees[label])
            refs[label] = f"{ref} ({sha[:12]})"
        print(f"# A = {refs['A']}\n# B = {refs['B']}\n# suite {args.suite} "
              f"{' '.join(suite_argv)}; {args.repeats} runs each, alternated", flush=True)
        runs, headers = {"A": [], "B": []}, {}
        for rep in range(args.repeats):
            for label in ("A", "B") if rep % 2 == 0 else ("B", "A"):
                run_out = tmp / "runs" / f"{label}{rep}"
                cmd = [sys.executable, "-m", "benchmarks", args.suite, *suite_argv,
                       "--out", str(run_out)]
                paths = [str(trees[label])] + ([os.environ["PYTHONPATH"]]
                                               if os.environ.get("PYTHONPATH") else [])
                env = dict(os.environ, PYTHONPATH=os.pathsep.join(paths))
                t0 = time.perf_counter()
                proc = subprocess.run(cmd, cwd=code, env=env, capture_output=True, text=True)
                wall = time.perf_counter() - t0
                if proc.returncode:
                    sys.stderr.write(proc.stdout[-3000:] + proc.stderr[-3000:])
                    print(f"run {label}{rep} failed (exit {proc.returncode})", file=sys.stderr)
                    return 1
                # one metrics file, SUITE.metrics.jsonl or with the suite's --tag suffix
                header, records = _metrics.read(next(run_out.glob("*.metrics.jsonl")))
                headers.setdefault(label, header)
                runs[label].append(records)
                print(f"run {rep} {label}: {wall:.1f} s, {len(records)} metrics, "
                      f"load {' '.join(f'{x:.2f}' for x in header['load'] or [])}",
                      flush=True)
        table = format_table(summarize(runs))
        print(table)
        with open(out / f"ab_{args.suite}.log", "w") as fh:
            for label in ("A", "B"):
                fh.write(f"# {label} = {refs[label]}\n")
                fh.write(format_header(headers[label], args.suite, headers[label]["command"])
                         + "\n")
            fh.write(f"# {args.repeats} runs each, alternated (A B, B A, ...); B/A: ratio "
                     "of the medians; paired: median of the runs' ratios B_i / A_i\n")
            fh.write(table + "\n")
        print(f"table: {out / f'ab_{args.suite}.log'}")
        return 0
    finally:
        for tree in added:
            if not args.keep:
                subprocess.run(["git", "-C", str(repo), "worktree", "remove", "--force",
                                str(tree)], capture_output=True)
        if args.keep:
            print(f"kept: {tmp}")
        else:
            shutil.rmtree(tmp, ignore_errors=True)
