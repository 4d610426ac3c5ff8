"""
Reversed Van der Pol: certified level sets over the true region of attraction
=============================================================================

The reversed Van der Pol oscillator has a stable origin whose region of attraction
is bounded by an unstable limit cycle. We certify two candidates of the paper's
benchmark, the quadratic from the linearization and a degree-6 SOS polynomial,
draw each certified sublevel set over the true region (the integrated cycle),
and mark the counterexample that rejected the first level above the certified one.

Runs headless; writes ``van_der_pol.png`` next to where it is started.
"""

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from roacert import LangevinSampler, ROACertifier  # noqa: E402
from roacert.ground_truth import load_vdp_reference  # noqa: E402
from roacert.lyapunov import PolynomialLyapunov, QuadraticLyapunov  # noqa: E402
from roacert.plotting import plot_bisection, plot_level_set_2d  # noqa: E402
from roacert.systems import VanDerPol  # noqa: E402

system = VanDerPol(mu=1.0)
reference = load_vdp_reference()
cycle = system.limit_cycle()
candidates = {
    "linearization quadratic": QuadraticLyapunov.from_linearization(system),
    "SOS degree 6": PolynomialLyapunov.from_terms(reference["candidates"][0]["V_terms"], 2),
}

# %%
# Certify each candidate and draw the result.
fig, axes = plt.subplots(1, 3, figsize=(15, 5))
rng = np.random.default_rng(0)
X = rng.uniform(-3, 3, size=(20000, 2))
in_roa = system.in_roa(X)
for ax, (name, V) in zip(axes[:2], candidates.items()):
    cert = ROACertifier(sampler=LangevinSampler(n_chains=512), confidence=0.99,
                        random_state=0).fit(system, V)
    share = cert.score(X, in_roa)
    plot_level_set_2d(V, cert.certified_rho_, ax=ax, roa_boundary=cycle,
                      label=f"certified V <= {cert.certified_rho_:.4g}")
    rejected = cert.history_[(cert.history_.status == "rejected")
                             & (cert.history_.rho > cert.certified_rho_)]
    if len(rejected):
        first = rejected.sort_values("rho").iloc[0]
        res = next(r for r in cert.results_ if r.rho == first.rho and r.counterexample is not None)
        plot_level_set_2d(V, res.rho, ax=ax, colors="tab:red", linestyles="dotted",
                          counterexamples=res.counterexample[None, :],
                          label=f"rejected V <= {res.rho:.4g}")
    ax.set_title(f"{name}: {100 * share:.1f}% of the true ROA")
    ax.legend(loc="lower right", fontsize=8)
    print(f"{name}: certified rho = {cert.certified_rho_:.5g}, "
          f"share of the true ROA = {100 * share:.1f}% ({cert.fit_time_:.1f} s)")

# %%
# The bisection trace of the last candidate: bounds (triangles) and observed
# maxima (dots) per level, coloured by status.
plot_bisection(cert.history_, ax=axes[2])
axes[2].set_title("bisection trace (SOS degree 6)")
fig.tight_layout()
fig.savefig("van_der_pol.png", dpi=110)
print("wrote van_der_pol.png")
