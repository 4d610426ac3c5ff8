"""
Swapping and grid-searching the steps of a certifier with scikit-learn tools
============================================================================

:class:`~roacert.ROACertifier` is a scikit-learn estimator composed of four
steps, each an estimator too: the sampler (:class:`~roacert.LangevinSampler`),
the block maxima (:class:`~roacert.BlockMaxima`), the tail estimator
(:class:`~roacert.GEVTailEstimator`) and the search
(:class:`~roacert.BisectionSearch`). Their parameters are reachable with the
double-underscore syntax (``sampler__temperature``), so :func:`sklearn.base.clone`,
``set_params`` and :class:`sklearn.model_selection.ParameterGrid` work as they do
for a scikit-learn pipeline.

We tune the sampler on the reversed Van der Pol oscillator with the quadratic
candidate of its linearization, whose exact largest level is known
(``rho* = 2.304478``), and measure how close each setting comes to it and at what
cost.
"""

# %%
# The base certifier and its parameters
# -------------------------------------
import time

import matplotlib.pyplot as plt
import numpy as np
from sklearn.base import clone
from sklearn.model_selection import ParameterGrid

from roacert import BisectionSearch, GEVTailEstimator, LangevinSampler, ROACertifier
from roacert.lyapunov import QuadraticLyapunov
from roacert.systems import VanDerPol

system = VanDerPol()
V = QuadraticLyapunov.from_linearization(system)
RHO_EXACT = 2.304478

base = ROACertifier(
    sampler=LangevinSampler(n_chains=128),
    search=BisectionSearch(rho_low=1.0, rho_high=4.0, rtol=0.02),
    random_state=0,
)
print(sorted(k for k in base.get_params() if k.startswith("sampler__"))[:6], "...")

# %%
# Swapping a whole step
# ---------------------
# ``clone`` copies the parameters, not the fitted state; ``set_params`` replaces a
# step. Here the default combined bound is compared with the profile-likelihood
# bound alone, which counts only when the GEV goodness-of-fit test passes.
for tail in (GEVTailEstimator(), GEVTailEstimator(method="profile")):
    cert = clone(base).set_params(tail_estimator=tail).fit(system, V)
    print(f"method={tail.method:9s} certified rho = {cert.certified_rho_:.4g} "
          f"({cert.certified_rho_ / RHO_EXACT:.1%} of rho*)")

# The profile bound certifies almost nothing here: the polished chain values
# crowd against their maximum, the GEV goodness-of-fit test rejects the model,
# and a rejected model gives no profile bound. The combined default falls back
# on the order-statistic bound, which does not assume a GEV (see the tail
# diagnostics example).

# %%
# A small grid over the sampler
# -----------------------------
# Each setting is fitted with the same seed. The score is the certified share of
# the exact level; a setting that certified a level *above* ``rho*`` would be a
# false certificate (none does). Larger grids run the same way; a parallel loop
# (``joblib.Parallel``) works because every fit carries its own seed.
grid = ParameterGrid({"sampler__temperature": [0.01, 0.2],
                      "sampler__n_chains": [96, 192]})
rows = []
for params in grid:
    cert = clone(base).set_params(**params)
    t0 = time.perf_counter()
    cert.fit(system, V)
    cr = cert.certificate_
    rows.append({**params, "rho": cert.certified_rho_, "time": time.perf_counter() - t0,
                 "slack": cr.upper_bound - cr.max_observed if cr is not None else np.nan})
    print(f"T={params['sampler__temperature']:<5} chains={params['sampler__n_chains']:<4} "
          f"rho={cert.certified_rho_:.4g} ({rows[-1]['time']:.1f} s)")
assert all(r["rho"] <= RHO_EXACT for r in rows)

# %%
# Certified share of ``rho*`` per setting
# ---------------------------------------
# Within the bracket ``[1, 4]`` and a 2% tolerance every setting reaches the
# same level here. What differs is the cost (printed above; wall times depend on
# the machine's load) and the slack of the certificate: how far its upper bound
# lies above the largest value the chains saw (smaller is tighter).
fig, (ax0, ax1) = plt.subplots(1, 2, figsize=(11, 4))
for n_chains, marker in ((96, "o"), (192, "s")):
    sel = [r for r in rows if r["sampler__n_chains"] == n_chains]
    temps = [r["sampler__temperature"] for r in sel]
    ax0.plot(temps, [r["rho"] / RHO_EXACT for r in sel], marker=marker,
             label=f"{n_chains} chains")
    ax1.plot(temps, [r["slack"] for r in sel], marker=marker, label=f"{n_chains} chains")
ax0.axhline(1.0, color="k", lw=0.8, ls="--", label="exact largest level")
ax0.set_ylabel(r"certified $\rho$ / $\rho^*$")
ax0.set_ylim(0.8, 1.02)
ax1.set_ylabel("bound slack (bound - max observed)")
ax1.set_yscale("log")
for ax in (ax0, ax1):
    ax.set_xscale("log")
    ax.set_xlabel("sampler__temperature")
    ax.legend()
ax0.set_title("grid search over the sampler")
fig.tight_layout()
plt.show()

best = max(rows, key=lambda r: (r["rho"], -r["time"]))
print("best setting:", {k: v for k, v in best.items() if k.startswith("sampler__")},
      f"rho = {best['rho']:.4g}", f"mean time {np.mean([r['time'] for r in rows]):.1f} s")
