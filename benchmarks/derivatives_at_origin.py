"""Time of the Jacobian of f and the Hessian of V at the origin by batched autograd.

For plain callables of dimension N: the Hessian of ``V = |x|^2`` and of the dense
non-quadratic ``V = |x|^2 + 0.1 sum((x W)^4)`` (:func:`roacert.lyapunov.hessian_at_origin`),
and the Jacobian of ``SeparableCubic.random(N)`` and of ``f = -x + x^3``
(:func:`roacert.systems.jacobian_at_origin`, batched). Each time is the median of
``--repeats`` runs; the error column is the largest deviation from the exact answer
(``2 I``; ``2 I`` again, the quartic term has no second-order part at 0;
``U diag(-a) U^T``; ``-I``). ``--rowwise`` adds the one-backward-pass-per-row
baseline (slow at large N).

Usage::

    python benchmarks/derivatives_at_origin.py [--sizes 500 2000 5000] [--repeats 3]
        [--cases 0 1 2 3] [--rowwise]

(from the repository root; ``--cases`` picks functions by their place in the list
above, 0 to 3).
"""

import argparse
import os
import platform
import statistics
import time

import numpy as np
import torch

from roacert.lyapunov import hessian_at_origin
from roacert.systems import ODESystem, SeparableCubic, jacobian_at_origin


def _median_time(fn, repeats):
    times, out = [], None
    for _ in range(repeats):
        t0 = time.perf_counter()
        out = fn()
        times.append(time.perf_counter() - t0)
    return statistics.median(times), out


def _dense_quartic(n):
    gen = torch.Generator().manual_seed(0)
    W = torch.randn(n, n, generator=gen, dtype=torch.float64) / np.sqrt(n)
    return (lambda x: (x ** 2).sum(-1) + 0.1 * ((x @ W.to(x.device)) ** 4).sum(-1),
            2.0 * np.eye(n))


def _separable_cubic(n):
    cubic = SeparableCubic.random(n, random_state=0)
    return cubic, cubic.U @ np.diag(-cubic.a) @ cubic.U.T


# (quantity, label, builder of (function, exact answer) for a dimension)
CASES = [
    ("hessian", "V = |x|^2", lambda n: ((lambda x: (x ** 2).sum(-1)), 2.0 * np.eye(n))),
    ("hessian", "V = |x|^2 + 0.1 sum((xW)^4)", _dense_quartic),
    ("jacobian", "SeparableCubic.random", _separable_cubic),
    ("jacobian", "f = -x + x^3",
     lambda n: (ODESystem(lambda x: -x + x ** 3, dim=n), -np.eye(n))),
]


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--sizes", type=int, nargs="+", default=[500, 2000, 5000])
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--cases", type=int, nargs="+", default=list(range(len(CASES))))
    parser.add_argument("--device", default="cpu")
    parser.add_argument("--rowwise", action="store_true",
                        help="also time one backward pass per row (chunk=1)")
    args = parser.parse_args()
    load = " ".join(f"{v:.2f}" for v in os.getloadavg())
    print(f"# roacert derivatives_at_origin | torch {torch.__version__} | threads "
          f"{torch.get_num_threads()} | {platform.machine()} | load {load} | "
          f"device {args.device} | median of {args.repeats}")
    print(f"{'N':>6} {'quantity':<9} {'function':<28} {'method':<9} {'time s':>8} "
          f"{'max error':>10}")
    for n in args.sizes:
        for kind, label, build in (CASES[i] for i in args.cases):
            fn, exact = build(n)
            methods = [("batched", None)] + ([("rowwise", 1)] if args.rowwise else [])
            for method, chunk in methods:
                if kind == "hessian":
                    def run(fn=fn, n=n, chunk=chunk):
                        return hessian_at_origin(fn, n, device=args.device, chunk=chunk)
                else:
                    # the batched path is the default above 256 dimensions; at or
                    # below, name a chunk to time it
                    batched = chunk if chunk is not None or n > 256 else n

                    def run(fn=fn, batched=batched):
                        return jacobian_at_origin(fn, device=args.device, chunk=batched)
                seconds, out = _median_time(run, args.repeats)
                err = float(np.max(np.abs(out - exact)))
                print(f"{n:>6} {kind:<9} {label:<28} {method:<9} {seconds:>8.3f} "
                      f"{err:>10.2e}", flush=True)


if __name__ == "__main__":
    main()
