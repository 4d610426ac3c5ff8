"""Fits on dense linear systems with a quadratic candidate of known answer (part ``core``).

For each N it prints the wall time of ``ROACertifier.fit`` (bracket ``[rho_low,
rho_high] = [0.5, 1]``: a linear system is certified at every level, so the search
ends at ``rho_high`` after the lower end, the upper end and the confirmation), the
certified level, the chains' upper bound of ``sup Vdot/V``
(``tail["upper_bound_chains"]``; the reported bound is raised to the limit at the
origin, here the exact value) and the exact value ``lambda_max(M^T P + P M, P)``,
with the relative excess of the bound.

A part of the throughput suite::

    python -m benchmarks throughput --parts core              # N = 10, 100, 500
    python -m benchmarks throughput --parts core --core-dims 10 50 --core-repeats 3 \
        --core-region boundary
"""

import time

import numpy as np

from benchmarks._metrics import emit
from roacert import BisectionSearch, LangevinSampler, ROACertifier
from roacert.ground_truth import linear_quadratic_case


def run(n, region, seed, n_chains):
    case = linear_quadratic_case(n, random_state=seed)
    cert = ROACertifier(sampler=LangevinSampler(n_chains=n_chains),
                        search=BisectionSearch(rho_low=0.5, rho_high=1.0),
                        region=region, random_state=seed)
    t0 = time.perf_counter()
    cert.fit(case.system, case.V)
    wall = time.perf_counter() - t0
    exact = case.exact(region, cert.certified_rho_ or 1.0)
    res = cert.certificate_
    # the chains' own bound: the reported one is raised to the limit at the origin,
    # the exact supremum of a linear system, which would hide a miss
    bound = res.upper_bound_chains if res is not None else np.nan
    return dict(N=n, seed=seed, fit_s=wall, rho=cert.certified_rho_, bound=bound,
                exact=exact, excess=(bound - exact) / abs(exact),
                valid=bool(bound >= exact), levels=len(cert.history_),
                bound_method=(res.tail.get("bound_method") if res is not None else None))


def core_fits(dims, repeats, region, n_chains):
    print(f"region={region} chains={n_chains}")
    print(f"{'N':>5} {'seed':>4} {'fit_s':>8} {'rho':>6} {'bound':>14} {'exact':>14} "
          f"{'excess':>10} {'valid':>5} {'levels':>6} method")
    for n in dims:
        rows = [run(n, region, seed, n_chains) for seed in range(repeats)]
        emit(f"core fit time | N={n} {region}", np.median([r["fit_s"] for r in rows]), "s")
        emit(f"core bound excess | N={n} {region}", np.median([r["excess"] for r in rows]))
        for r in rows:
            print(f"{r['N']:>5} {r['seed']:>4} {r['fit_s']:>8.2f} {r['rho']:>6.3g} "
                  f"{r['bound']:>14.8g} {r['exact']:>14.8g} {r['excess']:>10.2e} "
                  f"{str(r['valid']):>5} {r['levels']:>6} {r['bound_method']}")
        if repeats > 1:
            print(f"{n:>5} median fit_s {np.median([r['fit_s'] for r in rows]):.2f}, "
                  f"median excess {np.median([r['excess'] for r in rows]):.2e}, "
                  f"valid {sum(r['valid'] for r in rows)}/{len(rows)}")

