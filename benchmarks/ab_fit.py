"""A/B wall time of full fits (or of Langevin steps): two source trees, alternated in one run.

Timings on a shared machine drift by tens of percent between runs, so a speed-up
is measured here as the median of paired ratios: the fits of tree A and tree B
alternate (A B, B A, A B, ...), each in a fresh subprocess whose ``PYTHONPATH`` is
that tree, and every pair is timed under the same conditions.

Cases: ``linear`` is the dense linear benchmark (``linear_quadratic_case(N)``,
bracket ``[0.5, 1]``), ``cubic`` the rotated separable cubic
(``separable_cubic_case(N)``), both at confidence 0.9999 with the default sampler.
``langevin:C`` times Langevin steps alone on the whitened dense linear benchmark
with ``C`` chains, with the step timing of ``bench_throughput.py`` (no polishing,
no dither; the difference of runs with 5 and ``5 + k`` steps after an untimed
warm-up run, ``k`` such that the timed steps take about twice a run's fixed part),
and reports steps/s. ``setup:linear`` and ``setup:cubic`` time the fit's set-up
alone (``ROACertifier._prepare``: the checks at the origin, the whitening, the seed
directions and the level-independent region), the case being built untimed.

Usage::

    git worktree add /tmp/roacert-old <commit>
    python benchmarks/ab_fit.py /tmp/roacert-old . 500 linear float64 4
    python benchmarks/ab_fit.py /tmp/roacert-old . 500 langevin:4096 float32 3
    python benchmarks/ab_fit.py /tmp/roacert-old . 2000 setup:linear float64 3
"""

import json
import os
import subprocess
import sys

import numpy as np

# the step timing of bench_throughput.py (same warm-up, same choice of the number of
# timed steps), imported from this directory with the tree's roacert
STEPS_CHILD = r'''
import json, sys
sys.path.insert(0, sys.argv[5])
import bench_throughput as bt
from roacert._region import Region, preconditioner
from roacert.ground_truth import linear_quadratic_case
n, chains, dtype, seed = int(sys.argv[1]), int(sys.argv[2]), sys.argv[3], int(sys.argv[4])
case = linear_quadratic_case(n, random_state=0)
region = Region(case.system, case.V, 1.0, transform=preconditioner(case.V, n), dtype=dtype)
# trees before Region.sphere run the (N, 2N) product
width = n if getattr(region, "sphere", False) else 2 * n
bt._langevin_only(chains, dtype, 1, 0).sample(region)
guess = 2.0 * chains * n * width / 1e9 / bt.gemm_rate(chains, n, width, bt.DTYPES[dtype], 10)
print(json.dumps({"steps_per_s": 1.0 / bt.step_time(region, chains, dtype, 10, seed, guess)}))
'''

CHILD = r'''
import json, sys, time
from roacert import BisectionSearch, LangevinSampler, ROACertifier
from roacert.ground_truth import linear_quadratic_case, separable_cubic_case
n, family, dtype, seed = int(sys.argv[1]), sys.argv[2], sys.argv[3], int(sys.argv[4])
if family == "linear":
    case = linear_quadratic_case(n, random_state=0)
    search = BisectionSearch(rho_low=0.5, rho_high=1.0)
else:
    case = separable_cubic_case(n, random_state=0)
    search = BisectionSearch()
cert = ROACertifier(sampler=LangevinSampler(dtype=dtype), search=search, confidence=0.9999,
                    random_state=seed)
t0 = time.perf_counter()
cert.fit(case.system, case.V)
wall = time.perf_counter() - t0
bound = cert.certificate_.upper_bound if cert.certificate_ is not None else float("nan")
print(json.dumps({"wall": wall, "rho": cert.certified_rho_, "bound": bound,
                  "levels": len(cert.results_)}))
'''

SETUP_CHILD = r'''
import json, sys, time
from roacert import ROACertifier, LangevinSampler
from roacert.ground_truth import linear_quadratic_case, separable_cubic_case
n, family, dtype = int(sys.argv[1]), sys.argv[2], sys.argv[3]
make = linear_quadratic_case if family == "linear" else separable_cubic_case
case = make(n, random_state=0)
cert = ROACertifier(sampler=LangevinSampler(dtype=dtype), random_state=0)
t0 = time.perf_counter()
cert._prepare(case.system, case.V)
print(json.dumps({"wall": time.perf_counter() - t0, "rho": float("nan"), "bound": float("nan")}))
'''


def main(argv=None):
    argv = sys.argv[1:] if argv is None else argv
    if len(argv) != 6:
        sys.exit(__doc__)
    roots = [os.path.abspath(argv[0]), os.path.abspath(argv[1])]
    n, family, dtype, reps = int(argv[2]), argv[3], argv[4], int(argv[5])
    steps = family.startswith("langevin:")
    if steps:
        child, arg = STEPS_CHILD, family.split(":")[1]
    elif family.startswith("setup:"):
        child, arg = SETUP_CHILD, family.split(":")[1]
    else:
        child, arg = CHILD, family
    walls = {r: [] for r in roots}
    for rep in range(reps):
        for root in (roots if rep % 2 == 0 else roots[::-1]):
            env = dict(os.environ, PYTHONPATH=root, OMP_NUM_THREADS="2")
            out = subprocess.run([sys.executable, "-c", child, str(n), arg, dtype, str(rep),
                                  os.path.dirname(os.path.abspath(__file__))],
                                 env=env, cwd=os.path.dirname(root), capture_output=True,
                                 text=True)
            if out.returncode:
                sys.exit(out.stderr[-2000:])
            d = json.loads(out.stdout.strip().splitlines()[-1])
            if steps:
                # seconds per step, so that the ratio below is a speed-up as for fits
                walls[root].append(1.0 / d["steps_per_s"])
                print(f"{family} N={n} {dtype} rep {rep} {root}: "
                      f"{d['steps_per_s']:7.2f} steps/s", flush=True)
                continue
            walls[root].append(d["wall"])
            print(f"{family} N={n} {dtype} rep {rep} {root}: {d['wall']:6.1f} s "
                  f"rho {d['rho']:.6g} bound {d['bound']:.6g}"
                  + (f" levels {d['levels']}" if "levels" in d else ""), flush=True)
    a, b = (np.array(walls[r]) for r in roots)
    unit = "s/step" if steps else "s"
    print(f"{family} N={n} {dtype}: median A {np.median(a):.4g} {unit}, B {np.median(b):.4g} "
          f"{unit}, median paired ratio A/B {np.median(a / b):.2f}")


if __name__ == "__main__":
    main()
