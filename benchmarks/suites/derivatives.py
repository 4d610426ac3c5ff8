"""Any callable, any dimension: derivatives at the origin by batched autograd, a lambda fit.

Part ``timing``: the time of the Hessian of ``V`` and of the Jacobian of ``f`` at the
origin for plain callables of dimension N, by batched (vectorised, chunked)
autograd: the Hessian of ``V = |x|^2`` and of the dense non-quadratic
``V = |x|^2 + 0.1 sum((x W)^4)`` (:func:`roacert.lyapunov.hessian_at_origin`), and
the Jacobian of ``SeparableCubic.random(N)`` and of ``f = -x + x^3``
(:func:`roacert.systems.jacobian_at_origin`). Each time is the median of
``--repeats`` runs; the error column is the largest deviation from the exact answer
(``2 I``; ``2 I`` again, the quartic term has no second-order part at 0;
``U diag(-a) U^T``; ``-I``). ``--rowwise`` adds the one-backward-pass-per-row
baseline (slow at large N).

Part ``fit``: ``ROACertifier(random_state=seed).fit(cubic, V)`` on the dense rotated
separable cubic (``separable_cubic_case(N)``) with ``V = lambda x: (x ** 2).sum(-1)``,
a plain callable that exposes no structure (so the chains use the autograd path and
the Hessian is taken by batched autograd), against the exact largest level
``rho_star``; the same fit with the case's structured candidate beside it.

Usage::

    python -m benchmarks derivatives                 # N = 500, 2000, 5000; fit at N = 500
    python -m benchmarks derivatives --quick         # N = 200 and 500; fit at N = 50
    python -m benchmarks derivatives --parts timing --sizes 500 2000 5000 --repeats 3
    python -m benchmarks derivatives --parts fit --fit-dims 500 --fit-seeds 0 1
"""

import statistics
import time

import numpy as np
import torch

from benchmarks._metrics import emit
from roacert.lyapunov import hessian_at_origin
from roacert.systems import ODESystem, SeparableCubic, jacobian_at_origin

QUICK = dict(sizes=[200, 500], repeats=2, fit_dims=[50])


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


def add_arguments(ap):
    ap.add_argument("--parts", nargs="+", default=["timing", "fit"],
                    choices=["timing", "fit"])
    ap.add_argument("--sizes", type=int, nargs="+", default=[500, 2000, 5000])
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--cases", type=int, nargs="+", default=list(range(len(CASES))),
                    help="functions of the timing part by their place in the list, 0 to 3")
    ap.add_argument("--device", default="cpu")
    ap.add_argument("--rowwise", action="store_true",
                    help="also time one backward pass per row (chunk=1)")
    ap.add_argument("--fit-dims", type=int, nargs="+", default=[500])
    ap.add_argument("--fit-seeds", type=int, nargs="+", default=[0])


def run_timing(args):
    print(f"\n## derivatives at the origin (median of {args.repeats}, device {args.device})")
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
                emit(f"{kind} {label} {method} N={n} time", seconds, "s")
                emit(f"{kind} {label} {method} N={n} max error", err)


def run_fit(args):
    from roacert import ROACertifier
    from roacert.ground_truth import separable_cubic_case

    print("\n## rotated separable cubic, default ROACertifier, plain lambda V vs the "
          "structured candidate")
    print(f"{'N':>5} {'seed':>4} {'candidate':<22} {'level':>9} {'exact':>9} "
          f"{'ratio':>7} {'confirmed':>9} {'time s':>7}")
    for n in args.fit_dims:
        case = separable_cubic_case(n, random_state=0)
        candidates = [("lambda x: (x**2).sum(-1)", lambda x: (x ** 2).sum(-1)),
                      ("case.V (structured)", case.V)]
        for seed in args.fit_seeds:
            for label, V in candidates:
                t0 = time.perf_counter()
                cert = ROACertifier(random_state=seed).fit(case.system, V)
                seconds = time.perf_counter() - t0
                rho = cert.certified_rho_
                ratio = rho / case.rho_star
                print(f"{n:>5} {seed:>4} {label:<22} {rho:>9.5f} {case.rho_star:>9.5f} "
                      f"{ratio:>7.4f} {str(cert.confirmed_):>9} {seconds:>7.1f}",
                      flush=True)
                tag = "lambda" if label.startswith("lambda") else "structured"
                emit(f"cubic N={n} seed={seed} {tag} level / exact", ratio)
                emit(f"cubic N={n} seed={seed} {tag} fit time", seconds, "s")
                if rho > case.rho_star:
                    print(f"      FALSE CERTIFICATE: {rho} > exact {case.rho_star}")


def run(args):
    if "timing" in args.parts:
        run_timing(args)
    if "fit" in args.parts:
        run_fit(args)
