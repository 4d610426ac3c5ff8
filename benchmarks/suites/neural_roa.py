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
cvdp10, cvdp20
    :class:`~roacert.systems.CoupledVanDerPol` with 5 and 10 oscillators
    (``mu = 1``, ``coupling = 0.1``; 10 and 20 states) in the box ``scale`` times
    the oscillator's limit cycle's extent (``+-2.0087`` in ``x_i``, ``+-2.6732`` in
    ``y_i``), ``scale`` 1.1 and 0.8. No exact region is known: ``--n-mc`` states
    uniform in the box are simulated (RK4, :func:`roacert.validation.simulate`),
    and the certified share is the share of the converging ones that
    ``predict`` accepts, with a Clopper-Pearson 95% interval (given the number
    of converging states). Certified states that do not converge are counted, and
    400 states of the certified set (half on its rim,
    :func:`roacert.validation.sample_certified_set`) are simulated. Each
    candidate of ``--candidates`` is measured: ``quadratic``
    (:meth:`~roacert.lyapunov.QuadraticLyapunov.from_linearization`) and
    ``neural`` (one :class:`~roacert.lyapunov.NeuralLyapunov` trained on the
    uncoupled oscillator, :class:`~roacert.systems.VanDerPol` with ``mu = 1``, and
    composed over the oscillators by
    :class:`~roacert.lyapunov.SmoothMaxLyapunov`; its synthesis time is that
    training, once per run) and ``neural-full`` (one network on the whole state,
    trained in the box on ``--nd-samples`` states).

Usage::

    python -m benchmarks neural_roa --quick     # vdp1 only, minutes
    python -m benchmarks neural_roa             # all cases
    python -m benchmarks neural_roa --cases vdp3
    python -m benchmarks neural_roa --cases cvdp10 --candidates quadratic neural
"""

import argparse
import time

import numpy as np
import torch
from scipy.special import gammaln

from benchmarks.suites.coverage import clopper_pearson
from roacert import BisectionSearch, LangevinSampler, ROACertifier
from roacert.ground_truth import two_machine_roa_area, van_der_pol_roa_area
from roacert.lyapunov import NeuralLyapunov, QuadraticLyapunov, SmoothMaxLyapunov
from roacert.lyapunov._zubov import simulate_cost
from roacert.systems import CoupledVanDerPol, TwoMachinePower, VanDerPol
from roacert.validation import sample_certified_set, simulate

try:
    from benchmarks._metrics import emit
except ImportError:  # run as a plain script
    def emit(name, value, unit=""):
        return None

TWO_MACHINE_DOMAIN = ((-2.0, -3.0), (3.0, 1.5))
# the cases simulated in a box: (oscillators, scale of the box)
ND_CASES = {"cvdp10": (5, 1.1), "cvdp20": (10, 0.8)}
# the oscillator's trained candidate and its training time, shared by the cases of a run
_TRAINED = {}
# half-extent of the limit cycle of the reversed Van der Pol oscillator, mu = 1
_CYCLE_HALF = (2.0087, 2.6732)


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


def make_nd_case(name):
    """System and measuring box (lower, upper corners) of an n-D case."""
    n, scale = ND_CASES[name]
    half = scale * np.tile(np.asarray(_CYCLE_HALF), n)
    return CoupledVanDerPol(n_oscillators=n, mu=1.0, coupling=0.1), (-half, half)


def box_certifier(confidence, seed):
    """The certifier of the box cases: 128 chains of 150 steps, bisection to 5%."""
    sampler = LangevinSampler(n_chains=128, n_steps=150, n_polish_steps=300)
    return ROACertifier(sampler=sampler, search=BisectionSearch(rtol=0.05),
                        confidence=confidence, random_state=seed)


def ellipsoid_share(V, rho, low, high, roa_shares):
    """The exact volume of ``{x^T P x <= rho}`` over the simulated region's volume.

    ``roa_shares``: the region's share of the box, with its interval's ends.
    Returns the share for each (in the reverse order), or None when the ellipsoid
    leaves the box.
    """
    P = np.asarray(V.P)
    n = len(P)
    if np.any(np.sqrt(rho * np.diag(np.linalg.inv(P))) > high):
        return None
    log_ball = 0.5 * n * np.log(np.pi) - gammaln(0.5 * n + 1.0)
    log_vol = log_ball + 0.5 * n * np.log(rho) - 0.5 * np.linalg.slogdet(P)[1]
    log_box = np.sum(np.log(high - low))
    return tuple(float(np.exp(log_vol - log_box - np.log(r))) for r in roa_shares[::-1])


def evaluate_mc(name, candidate, args):
    """Certified volume share of the simulated region of attraction in the box."""
    system, (low, high) = make_nd_case(name)
    t0 = time.perf_counter()
    if candidate == "quadratic":
        V = QuadraticLyapunov.from_linearization(system)
    elif candidate == "neural":
        if "oscillator" not in _TRAINED:  # one training for every case of the run
            _TRAINED["oscillator"] = NeuralLyapunov(
                dim=2, random_state=args.seed, n_rounds=args.rounds,
                verbose=args.verbose).fit(VanDerPol(1.0))
            _TRAINED["time"] = time.perf_counter() - t0
        blocks = [[2 * i, 2 * i + 1] for i in range(system.n_oscillators)]
        V = SmoothMaxLyapunov([_TRAINED["oscillator"]], blocks, sharpness=args.sharpness)
    else:  # one network on the whole state
        V = NeuralLyapunov(dim=system.dim, random_state=args.seed, n_rounds=args.rounds,
                           n_samples=args.nd_samples, verbose=args.verbose).fit(
                               system, [low, high])
    t_syn = _TRAINED.get("time", 0.0) if candidate == "neural" else time.perf_counter() - t0
    t0 = time.perf_counter()
    cert = box_certifier(args.confidence, args.seed).fit(system, V)
    t_cert = time.perf_counter() - t0
    rho = cert.certified_rho_
    rng = np.random.default_rng(args.seed)
    X = rng.uniform(low, high, size=(args.n_mc, system.dim))
    t0 = time.perf_counter()
    conv, _ = simulate(system, X, dt=0.02)
    # the certified set lies in {V <= rho}: predict (a radial search) only there
    with torch.no_grad():
        below = (V(torch.as_tensor(X)) <= rho).numpy()
    inside = np.zeros(len(X), dtype=bool)
    if below.any():
        inside[below] = cert.predict(X[below])
    k, n = int((inside & conv).sum()), int(conv.sum())
    rim, _ = sample_certified_set(cert, 400, random_state=args.seed)
    rim_conv, _ = simulate(system, rim, dt=0.02)
    roa_ci = clopper_pearson(n, len(X))
    exact = None
    if candidate == "quadratic" and rho > 0:
        exact = ellipsoid_share(V, rho, low, high, (roa_ci[0], n / len(X), roa_ci[1]))
    return dict(case=name, candidate=candidate, dim=system.dim, rho=rho,
                n_mc=len(X), n_conv=n, roa_share=n / len(X), roa_ci=roa_ci, k=k,
                share=k / max(n, 1), ci=clopper_pearson(k, n), exact=exact,
                wrong=int((inside & ~conv).sum()), rim_ok=int(rim_conv.sum()),
                rim_n=len(rim), t_syn=t_syn, t_cert=t_cert, t_mc=time.perf_counter() - t0)


def run_mc(args):
    print(f"box cases: {args.n_mc} states uniform in the box, RK4 step 0.02, "
          "Clopper-Pearson 95% intervals; certifier: confidence "
          f"{args.confidence}, 128 chains of 150 steps, bisection to 5%")
    print("| case | dim | candidate | certified level | ROA share of the box | certified "
          "share of the ROA | exact ellipsoid volume / simulated ROA volume | certified, "
          "converging / converging | certified, not "
          "converging | certified states converging | synthesis s | certification s | "
          "simulation s |")
    print("|---|---|---|---|---|---|---|---|---|---|---|---|---|")
    for name in [c for c in args.cases if c in ND_CASES]:
        for candidate in args.candidates:
            r = evaluate_mc(name, candidate, args)
            emit(f"certified share | {name} | {candidate}", r["share"])
            exact = "-" if r["exact"] is None else (
                f"{r['exact'][1]:.2e} ({r['exact'][0]:.2e}-{r['exact'][2]:.2e})")
            emit(f"synthesis time | {name} | {candidate}", r["t_syn"], "s")
            emit(f"certification time | {name} | {candidate}", r["t_cert"], "s")
            print(f"| {name} | {r['dim']} | {candidate} | {r['rho']:.5g} | "
                  f"{r['roa_share']:.4f} ({r['roa_ci'][0]:.4f}-{r['roa_ci'][1]:.4f}) | "
                  f"{100 * r['share']:.3f}% ({100 * r['ci'][0]:.3f}-"
                  f"{100 * r['ci'][1]:.3f}%) | {exact} | {r['k']}/{r['n_conv']} | "
                  f"{r['wrong']} | "
                  f"{r['rim_ok']}/{r['rim_n']} | {r['t_syn']:.0f} | {r['t_cert']:.0f} | "
                  f"{r['t_mc']:.0f} |", flush=True)


def rim_states(V, rho, n=200, share=0.999, r_max=50.0):
    """States at ``V = share * rho`` on ``n`` rays at equal angles (first crossing)."""
    angles = 2 * np.pi * np.arange(n) / n
    d = torch.as_tensor(np.stack([np.cos(angles), np.sin(angles)], 1))
    r = torch.linspace(0.0, r_max, 5001, dtype=torch.float64)[1:]
    first = []
    with torch.no_grad():
        for i in range(0, n, 64):  # 64 rays of 5000 states at a time
            dd = d[i:i + 64]
            vals = V((dd[:, None, :] * r[None, :, None]).reshape(-1, 2)).reshape(len(dd), -1)
            first.append((vals > share * rho).float().argmax(1))
    first = torch.cat(first)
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
    polar = np.nan
    if isinstance(system, VanDerPol):  # inside the limit cycle
        wrong = int((in_set & ~system.in_roa(grid.numpy())).sum())
        # the certified set's area from the first crossings on 4096 rays (polar
        # formula, second order in the angle step): a check of the grid count
        r = rim_states(V, rho, n=4096, share=1.0).norm(dim=1).numpy()
        polar = float(0.5 * np.sum(r * r) * 2.0 * np.pi / len(r))
    else:
        conv_cells, _ = simulate_cost(system, grid[torch.as_tensor(in_set)], t_end=40.0,
                                      dt=0.05, scale=float(np.max(high - low)) / 2)
        wrong = int((~conv_cells).sum())
    return dict(case=name, true_area=true_area, true_err=true_err, rho=rho, area=area,
                share=area / true_area, polar_share=polar / true_area, t_syn=t_syn, t_cert=t_cert,
                rim_ok=int(conv.sum()), rim_n=len(rim), wrong=wrong, beyond=beyond,
                best_round=V.best_round_)


def add_arguments(ap):
    ap.add_argument("--cases", nargs="+", default=["vdp1", "vdp3", "two-machine"],
                    choices=["vdp1", "vdp3", "two-machine", *ND_CASES])
    ap.add_argument("--candidates", nargs="+", default=["quadratic", "neural"],
                    choices=["quadratic", "neural", "neural-full"],
                    help="candidates of the box cases")
    ap.add_argument("--sharpness", type=float, default=20.0,
                    help="sharpness of the smooth maximum of the box cases' neural candidate")
    ap.add_argument("--n-mc", type=int, default=200_000,
                    help="simulated states of the box cases")
    ap.add_argument("--nd-samples", type=int, default=20_000,
                    help="labelled training states of the box cases")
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
    if any(c in ND_CASES for c in args.cases):
        run_mc(args)
    if all(c in ND_CASES for c in args.cases):
        return
    print("| case | true area | certified level | certified area | share | synthesis s | "
          "certification s | rim states converging | rim states outside the box | "
          "grid cells outside the true ROA | share from 4096 rays |")
    print("|---|---|---|---|---|---|---|---|---|---|---|")
    for name in [c for c in args.cases if c not in ND_CASES]:
        r = evaluate(name, args)
        emit(f"certified share | {name}", r["share"])
        emit(f"synthesis time | {name}", r["t_syn"], "s")
        emit(f"certification time | {name}", r["t_cert"], "s")
        print(f"| {name} | {r['true_area']:.5f} +- {r['true_err']:.1g} | {r['rho']:.5g} | "
              f"{r['area']:.4f} | {100 * r['share']:.2f}% | {r['t_syn']:.0f} | "
              f"{r['t_cert']:.0f} | {r['rim_ok']}/{r['rim_n']} | {r['beyond']} | {r['wrong']} | "
              f"{100 * r['polar_share']:.3f}% |",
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
