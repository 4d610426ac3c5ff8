"""False-certificate audit: seeded runs on systems whose exact largest level is known.

For each case it runs ``ROACertifier(confidence=c).fit`` over many seeds and counts
certificates issued *above* the exact largest level (false certificates), with a
Clopper-Pearson 95% interval, against the nominal rate ``1 - c`` (the level reported
after ``confirm=True`` is re-tested by fresh, independent chains, so under the
method's assumptions a false certificate has probability at most ``1 - c``).

Cases
-----
vdp-quad
    Reversed Van der Pol with the linearization quadratic; exact level 2.304478.
cubic-N, cubic-N-sS
    Rotated separable cubic (``roacert.ground_truth.separable_cubic_case``, seeded ``N``
    or ``S``), ``V = |x|^2``; exact level ``min_i a_i / b_i``. Its ``2N`` vertices are
    local maxima of different heights, and in some instances the highest one has a
    basin too small for the chains (``cubic-100-s0``, ``cubic-200-s0``: the instances of
    the scalability suite).
bump-N (the hard case)
    ``f(x) = -x + 0.1 |x|^2 x + A exp(-|x - c|^2 / (2 w^2)) x`` with ``V = |x|^2``:
    ``Vdot = 2 |x|^2 (-1 + 0.1 |x|^2 + A exp(-|x - c|^2 / (2 w^2)))``. Outside the bump
    the level 10 is exact; the bump makes ``Vdot > 0`` exactly on (a slightly deformed)
    ball around ``c`` (``|c| = 1``, a seeded random direction), so the exact largest
    level is the smallest ``|x|^2`` at which ``-1 + 0.1 |x|^2 + A exp(...) = 0`` along
    the ray to ``c`` (computed by root finding below). The violating region is a thin target: its
    angular radius is about ``w sqrt(2 ln A)``, a vanishing share of the sphere as the
    dimension grows, and the gradient of ``Vdot`` points at it only from nearby.

For every false certificate the table says whether the coverage evidence of the
certifying run (``history_`` column ``warning``) flagged it.

Usage::

    python -m benchmarks audit --quick          # 5 runs per case, minutes
    python -m benchmarks audit --runs 50        # the full audit
"""

import time

import numpy as np
import torch
from scipy.optimize import brentq

from benchmarks._metrics import emit
from benchmarks.suites.coverage import clopper_pearson
from roacert import LangevinSampler, ROACertifier
from roacert.ground_truth import separable_cubic_case
from roacert.lyapunov import QuadraticLyapunov
from roacert.systems import VanDerPol

RHO_VDP = 2.304478


class Bump:
    """The hard case: a thin violating bump on a stable cubic system."""

    def __init__(self, dim, amplitude=np.e ** 2, width=0.05):
        self.dim = dim
        self.amplitude = float(amplitude)
        self.width = float(width)
        # a random unit direction, not an axis: the linearisation here is -I, whose
        # eigenvectors (the sampler's seeded start rays) may come out as the axes
        c = np.random.RandomState(dim).standard_normal(dim)
        self.c = c / np.linalg.norm(c)

    def __call__(self, x):
        c = torch.as_tensor(self.c, dtype=x.dtype, device=x.device)
        r2 = (x ** 2).sum(1, keepdim=True)
        bump = self.amplitude * torch.exp(-((x - c) ** 2).sum(1, keepdim=True)
                                          / (2 * self.width ** 2))
        return -x + 0.1 * r2 * x + bump * x

    def __repr__(self):
        return f"Bump(dim={self.dim}, amplitude={self.amplitude:.4g}, width={self.width})"

    def exact_level(self):
        """Smallest ``|x|^2`` with ``Vdot = 0``: along the ray to ``c``, where it is first met."""
        A, w = self.amplitude, self.width

        def g(t):  # Vdot / (2 |x|^2) at x = t c
            return -1.0 + 0.1 * t * t + A * np.exp(-((t - 1.0) ** 2) / (2 * w * w))

        t0 = brentq(g, 0.0, 1.0)  # g(0) < 0 < g(1) = A - 0.9
        return t0 * t0


def make_case(name):
    if name == "vdp-quad":
        system = VanDerPol()
        return system, QuadraticLyapunov.from_linearization(system), RHO_VDP
    kind, n, *rest = name.split("-")
    n = int(n)
    if kind == "cubic":
        # "cubic-N" is the instance seeded N; "cubic-N-sS" the instance seeded S
        seed = int(rest[0][1:]) if rest else n
        case = separable_cubic_case(n, random_state=seed)
        return case.system, case.V, case.rho_star
    if kind == "bump":
        system = Bump(n)
        return system, QuadraticLyapunov(np.eye(n)), system.exact_level()
    raise ValueError(name)


def audit(name, runs, confidence, n_chains):
    system, V, exact = make_case(name)
    false, flagged, levels, times = 0, 0, [], []
    for seed in range(runs):
        cert = ROACertifier(sampler=LangevinSampler(n_chains=n_chains),
                            confidence=confidence, random_state=seed)
        t0 = time.perf_counter()
        cert.fit(system, V)
        times.append(time.perf_counter() - t0)
        levels.append(cert.certified_rho_)
        if cert.certified_rho_ > exact * (1 + 1e-9):
            false += 1
            warn = cert.certificate_.evidence.get("warning") if cert.certificate_ else None
            flagged += bool(warn)
    lo, hi = clopper_pearson(false, runs)
    return dict(case=name, exact=exact, runs=runs, false=false, lo=lo, hi=hi,
                nominal=1 - confidence, flagged=flagged,
                median_level=float(np.median(levels)),
                median_share=float(np.median(levels) / exact),
                median_s=float(np.median(times)))


def add_arguments(ap):
    ap.add_argument("--runs", type=int, default=30)
    ap.add_argument("--confidence", type=float, default=0.99)
    ap.add_argument("--n-chains", type=int, default=1024)
    ap.add_argument("--cases", nargs="+",
                    default=["vdp-quad", "cubic-10", "bump-2", "bump-10"])


QUICK = dict(runs=5)


def run(args):
    runs = args.runs
    print(f"audit: confidence {args.confidence} | chains {args.n_chains}")
    print("| case | exact level | runs | false certificates | 95% CI | nominal rate | "
          "flagged by evidence | median level / exact | median fit s |")
    print("|---|---|---|---|---|---|---|---|---|")
    for name in args.cases:
        r = audit(name, runs, args.confidence, args.n_chains)
        emit(f"false certificates | {name}", r["false"])
        emit(f"median level / exact | {name}", r["median_share"])
        emit(f"median fit time | {name}", r["median_s"], "s")
        print(f"| {r['case']} | {r['exact']:.6g} | {r['runs']} | {r['false']} | "
              f"[{r['lo']:.3f}, {r['hi']:.3f}] | {r['nominal']:.3g} | "
              f"{r['flagged']}/{r['false']} | {r['median_share']:.4f} | {r['median_s']:.1f} |",
              flush=True)

