"""The ``roacert`` command line.

``roacert demo`` certifies the reversed Van der Pol oscillator with the quadratic
candidate of its linearization, prints the result and saves a figure.

Exit codes: 0 when a positive level was certified, 1 when none was, 2 on a usage
or input error.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time

__all__ = ["main"]


def _demo(args):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from roacert import ROACertifier
    from roacert.lyapunov import QuadraticLyapunov
    from roacert.plotting import plot_level_set_2d
    from roacert.systems import VanDerPol

    system = VanDerPol()
    V = QuadraticLyapunov.from_linearization(system)
    t0 = time.perf_counter()
    cert = ROACertifier(confidence=args.confidence, random_state=args.seed,
                        verbose=0 if args.json else 1).fit(system, V)
    elapsed = time.perf_counter() - t0
    os.makedirs(args.out, exist_ok=True)
    fig_path = os.path.join(args.out, "roacert_demo_vdp.png")
    cycle = system.limit_cycle()
    ax = plot_level_set_2d(V, cert.certified_rho_, roa_boundary=cycle,
                           label=f"certified V <= {cert.certified_rho_:.4g}")
    rejected = [r.counterexample for r in cert.results_ if r.counterexample is not None]
    if rejected:
        ax.plot(*rejected[0], "x", color="tab:red", ms=9, mew=2,
                label="counterexample (first rejected level)")
    ax.legend(loc="lower right", fontsize=8)
    ax.set_title("Reversed Van der Pol: certified sublevel set")
    ax.figure.savefig(fig_path, dpi=120, bbox_inches="tight")
    plt.close(ax.figure)
    cr = cert.certificate_
    summary = {
        "system": "reversed Van der Pol (mu=1)",
        "candidate": "quadratic from the linearization (A^T P + P A = -I)",
        "certified_rho": cert.certified_rho_,
        "exact_rho": 2.304478,
        "confidence": cr.confidence if cr else args.confidence,
        "upper_bound": cr.upper_bound if cr else None,
        "levels_tried": len(cert.results_),
        "wall_time_s": round(elapsed, 2),
        "figure": fig_path,
    }
    if args.json:
        print(json.dumps(summary, indent=1))
    else:
        print()
        print(f"certified level rho = {cert.certified_rho_:.6g} "
              f"(exact largest level 2.304478, {cert.certified_rho_ / 2.304478:.1%} of it)")
        if cr is not None:
            print(f"upper {cr.confidence:g}-confidence bound of sup Vdot/V: "
                  f"{cr.upper_bound:.5g} < 0")
        print(f"{len(cert.results_)} levels tried in {elapsed:.1f} s; figure: {fig_path}")
    return 0 if cert.certified_rho_ > 0 else 1


def build_parser():
    """The argument parser of the ``roacert`` command."""
    parser = argparse.ArgumentParser(prog="roacert", description=__doc__.split("\n")[0])
    sub = parser.add_subparsers(dest="command", required=True)
    demo = sub.add_parser("demo", help="certify reversed Van der Pol (the README's main job)")
    demo.add_argument("--confidence", type=float, default=0.99)
    demo.add_argument("--seed", type=int, default=0)
    demo.add_argument("--out", default=".", help="folder for the figure")
    demo.add_argument("--json", action="store_true", help="print the result as JSON")
    demo.set_defaults(func=_demo)
    return parser


def main(argv=None):
    """Entry point of the ``roacert`` console script."""
    parser = build_parser()
    try:
        args = parser.parse_args(argv)
    except SystemExit as exc:
        return 2 if exc.code else 0
    try:
        return args.func(args)
    except (ValueError, TypeError) as exc:
        print(f"roacert: error: {exc}", file=sys.stderr)
        return 2


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
