"""Trained neural candidates: certified share of the true region of attraction.

For each case, ``NeuralLyapunov(...).fit(system)`` trains a candidate (a heuristic)
and ``ROACertifier(confidence=0.99).fit(system, V)`` certifies its largest level.
The certified set (the star-shaped component of ``{V <= rho}``) is then measured
independently: its area on a 400 x 400 grid of ``ROACertifier.predict`` against
the true area of the region of attraction, and 200
states just inside its rim (``V = 0.999 rho`` on rays at equal angles) simulated
with RK4: every one must converge to the origin.

Cases
-----
vdp1, vdp3
    Reversed Van der Pol, ``mu = 1`` and ``3``; true area inside the unstable
    limit cycle (:func:`roacert.ground_truth.van_der_pol_roa_area`: backward
    integration, shoelace).
two-machine
    :class:`~roacert.systems.TwoMachinePower` in the domain ``[-2, 3] x [-3, 1.5]``;
    true area in the domain from the stable manifold of the saddle
    (:func:`roacert.ground_truth.two_machine_roa_area`), and the share of it
    covered by the certified set's part inside the domain. The grid cells of the
    certified set are simulated (RK4, 40 s): those that do not converge are
    counted.

Usage::

    python -m benchmarks neural_roa --quick     # vdp1 only, minutes
    python -m benchmarks neural_roa             # all cases
    python -m benchmarks neural_roa --cases vdp3
"""

import argparse
import time

import numpy as np
import torch

from roacert import ROACertifier
from roacert.ground_truth import two_machine_roa_area, van_der_pol_roa_area
from roacert.lyapunov import NeuralLyapunov
from roacert.lyapunov._zubov import simulate_cost
from roacert.systems import TwoMachinePower, VanDerPol

try:
    from benchmarks._metrics import emit
except ImportError:  # run as a plain script
    def emit(name, value, unit=""):
        return None

TWO_MACHINE_DOMAIN = ((-2.0, -3.0), (3.0, 1.5))


def make_case(name):
    """System, training domain (None: the default), measuring box, true area, error,
    training parameters."""
    if name in ("vdp1", "vdp3"):
        mu = 1.0 if name == "vdp1" else 3.0
        system = VanDerPol(mu)
        cycle = system.limit_cycle(4000)
        half = 1.1 * np.abs(cycle).max(0)
        area, err = van_der_pol_roa_area(mu)
        return system, None, (-half, half), area, err, {}
    if name == "two-machine":
        system = TwoMachinePower()
        low, high = map(np.asarray, TWO_MACHINE_DOMAIN)
        area, err = two_machine_roa_area(low, high)
        # slow decay (rate 0.25): a longer horizon for the simulated labels
        return system, [low, high], (low, high), area, err, {"t_end": 60.0}
    raise ValueError(f"unknown case {name!r}")


def rim_states(V, rho, n=200, share=0.999, r_max=50.0):
    """States at ``V = share * rho`` on ``n`` rays at equal angles (first crossing)."""
    angles = 2 * np.pi * np.arange(n) / n
    d = torch.as_tensor(np.stack([np.cos(angles), np.sin(angles)], 1))
    r = torch.linspace(0.0, r_max, 5001, dtype=torch.float64)[1:]
    with torch.no_grad():
        vals = V((d[:, None, :] * r[None, :, None]).reshape(-1, 2)).reshape(n, -1)
    first = (vals > share * rho).float().argmax(1)
    lo, hi = r[(first - 1).clamp(min=0)].clone(), r[first].clone()
    for _ in range(50):
        mid = 0.5 * (lo + hi)
        with torch.no_grad():
            above = V(d * mid[:, None]) > share * rho
        hi, lo = torch.where(above, mid, hi), torch.where(above, lo, mid)
    return d * lo[:, None]


def evaluate(name, args):
    system, domain, (low, high), true_area, true_err, kw = make_case(name)
    torch.manual_seed(0)
    t0 = time.perf_counter()
    V = NeuralLyapunov(dim=2, random_state=args.seed, n_rounds=args.rounds,
                       verbose=args.verbose, **kw).fit(system, domain)
    t_syn = time.perf_counter() - t0
    t0 = time.perf_counter()
    cert = ROACertifier(confidence=args.confidence, random_state=args.seed).fit(system, V)
    t_cert = time.perf_counter() - t0
    rho = cert.certified_rho_
    n = args.n_grid
    h = (np.asarray(high) - np.asarray(low)) / n
    xs, ys = (low[k] + h[k] * (np.arange(n) + 0.5) for k in range(2))
    grid = torch.as_tensor(np.stack(np.meshgrid(xs, ys), -1).reshape(-1, 2))
    in_set = cert.predict(grid.numpy())
    area = float(in_set.sum() * h[0] * h[1])
    rim = rim_states(V, rho)
    conv, _ = simulate_cost(system, rim, t_end=60.0, dt=0.01,
                            scale=float(np.max(np.asarray(high) - np.asarray(low))) / 2)
    # rim states outside the box: the certified set extends beyond the domain (the
    # area and share count its part inside the box only)
    beyond = int((~((rim.numpy() >= low) & (rim.numpy() <= high)).all(1)).sum())
    if isinstance(system, VanDerPol):  # inside the limit cycle
        wrong = int((in_set & ~system.in_roa(grid.numpy())).sum())
    else:
        conv_cells, _ = simulate_cost(system, grid[torch.as_tensor(in_set)], t_end=40.0,
                                      dt=0.05, scale=float(np.max(high - low)) / 2)
        wrong = int((~conv_cells).sum())
    return dict(case=name, true_area=true_area, true_err=true_err, rho=rho, area=area,
                share=area / true_area, t_syn=t_syn, t_cert=t_cert,
                rim_ok=int(conv.sum()), rim_n=len(rim), wrong=wrong, beyond=beyond,
                best_round=V.best_round_)


def add_arguments(ap):
    ap.add_argument("--cases", nargs="+", default=["vdp1", "vdp3", "two-machine"])
    ap.add_argument("--confidence", type=float, default=0.99)
    ap.add_argument("--rounds", type=int, default=3)
    ap.add_argument("--n-grid", type=int, default=400)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--verbose", type=int, default=0)


QUICK = dict(cases=["vdp1"])


def run(args):
    torch.set_num_threads(1)
    print(f"neural_roa: confidence {args.confidence} | rounds {args.rounds} | "
          f"seed {args.seed} | torch threads 1")
    print("| case | true area | certified level | certified area | share | synthesis s | "
          "certification s | rim states converging | rim states outside the box | "
          "grid cells outside the true ROA |")
    print("|---|---|---|---|---|---|---|---|---|---|")
    for name in args.cases:
        r = evaluate(name, args)
        emit(f"certified share | {name}", r["share"])
        emit(f"synthesis time | {name}", r["t_syn"], "s")
        emit(f"certification time | {name}", r["t_cert"], "s")
        print(f"| {name} | {r['true_area']:.5f} +- {r['true_err']:.1g} | {r['rho']:.5g} | "
              f"{r['area']:.4f} | {100 * r['share']:.2f}% | {r['t_syn']:.0f} | "
              f"{r['t_cert']:.0f} | {r['rim_ok']}/{r['rim_n']} | {r['beyond']} | {r['wrong']} |",
              flush=True)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    add_arguments(ap)
    ap.add_argument("--quick", action="store_true")
    args = ap.parse_args(argv)
    if args.quick:
        for key, value in QUICK.items():
            setattr(args, key, value)
    run(args)


if __name__ == "__main__":
    main()
