"""Levels whose supremum of ``Vdot / V`` is reached at the origin (a stabilising cubic).

``f(x) = A x - x^3`` (elementwise cube) with a quadratic ``V``: the cubic only lowers
``Vdot / V``, so its supremum on every ``{0 < V <= rho}`` is the limit at the origin,
the top eigenvalue ``core_rate`` of the linearization's pencil ``(A^T P + P A, P)``
(exact). The chains approach the origin only down to the core ``{V < 1e-6 rho}`` and
from outside. For each case, level and seed the table gives the chains' bound
(``tail["upper_bound_chains"]``), the reported bound (raised to ``core_rate`` where
the chains' bound lies below it), the largest observed value and the status. The
summary counts the runs whose chains' bound lies below the exact supremum (the bound
failing to cover it) and below the observed maximum (which, without the floor, left
the level inconclusive: "the upper bound lies below a value the sampler observed").
A study of the coverage suite::

    python -m benchmarks coverage --only core-limit [--core-seeds 4]

Cases: ``core2`` (``A = [[-1, 2], [-2, -1]]``, ``P = [[2, .3], [.3, 1]]``) and
``core10`` (a seeded dense stable ``A``, ``V`` from the Lyapunov equation of the
linearization), levels 0.1, 0.3, 1; ``LangevinSampler(n_chains=512)``, confidence
0.99.
"""

import time

import numpy as np
import scipy.linalg
import torch

from benchmarks._metrics import emit
from roacert import LangevinSampler, ROACertifier
from roacert.lyapunov import QuadraticLyapunov
from roacert.systems import ODESystem


def cases():
    A2 = np.array([[-1.0, 2.0], [-2.0, -1.0]])
    P2 = np.array([[2.0, 0.3], [0.3, 1.0]])
    rng = np.random.default_rng(1)
    d = 10
    A10 = rng.normal(size=(d, d)) / np.sqrt(d) - 1.5 * np.eye(d)
    out = {}
    for name, A, P in (("core2", A2, P2), ("core10", A10, None)):
        At = torch.as_tensor(A.T)
        f = ODESystem(lambda x, At=At: x @ At.to(x.dtype) - x ** 3, dim=A.shape[0], name=name)
        V = QuadraticLyapunov(P) if P is not None else QuadraticLyapunov.from_linearization(f)
        P = V.P
        rate = float(scipy.linalg.eigh(A.T @ P + P @ A, P, eigvals_only=True).max())
        out[name] = (f, V, rate)
    return out


def core_limit_study(seeds):
    print(f"{'case':<7} {'rho':>4} {'seed':>4} {'status':<13} {'chains bound':>13} "
          f"{'bound':>13} {'max observed':>13} {'exact sup':>13} {'s':>5}")
    for name, (f, V, rate) in cases().items():
        below_sup = below_obs = 0
        statuses = {}
        n = 0
        for rho in (0.1, 0.3, 1.0):
            for seed in range(seeds):
                t0 = time.perf_counter()
                res = ROACertifier(sampler=LangevinSampler(n_chains=512),
                                   random_state=seed).certify_level(f, V, rho)
                chains = res.upper_bound_chains
                below_sup += chains < rate
                below_obs += chains < res.max_observed
                statuses[res.status] = statuses.get(res.status, 0) + 1
                n += 1
                print(f"{name:<7} {rho:>4} {seed:>4} {res.status:<13} {chains:>13.8g} "
                      f"{res.upper_bound:>13.8g} {res.max_observed:>13.8g} {rate:>13.8g} "
                      f"{time.perf_counter() - t0:>5.1f}", flush=True)
        emit(f"chains' bound below the exact supremum | {name}", below_sup / n)
        emit(f"chains' bound below the observed maximum | {name}", below_obs / n)
        print(f"{name}: chains' bound below the exact supremum in {below_sup} of {n} runs, "
              f"below the observed maximum in {below_obs}; statuses "
              + ", ".join(f"{k} {v}" for k, v in sorted(statuses.items())), flush=True)

