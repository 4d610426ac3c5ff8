"""
Van der Pol: three Lyapunov candidates against the true region of attraction
============================================================================

The reversed Van der Pol oscillator

.. math:: \\dot x_1 = -x_2, \\qquad \\dot x_2 = x_1 - \\mu (1 - x_1^2) x_2

has a stable origin whose region of attraction (ROA) is bounded by an unstable
limit cycle, so the true ROA is known: the inside of the integrated cycle. We
certify three candidates ``V`` and compare each certified sublevel set
``{V <= rho}`` with it:

* the quadratic of the linearization (``A^T P + P A = -I``),
* a degree-6 sum-of-squares (SOS) polynomial shipped with roacert
  (:func:`~roacert.ground_truth.load_vdp_reference`),
* a :class:`~roacert.lyapunov.DictGramLyapunov`, a Gram-matrix polynomial trained
  by gradient descent on the decrease condition.

The certified share of the true ROA is estimated by Monte Carlo with
:meth:`ROACertifier.score <roacert.ROACertifier.score>`.
"""

# %%
# The system, the true ROA and the three candidates
# -------------------------------------------------
import matplotlib.pyplot as plt
import numpy as np

from roacert import BisectionSearch, LangevinSampler, ROACertifier
from roacert.ground_truth import load_vdp_reference
from roacert.lyapunov import DictGramLyapunov, PolynomialLyapunov, QuadraticLyapunov
from roacert.plotting import plot_bisection, plot_certified_region
from roacert.systems import VanDerPol

system = VanDerPol(mu=1.0)
cycle = system.limit_cycle()  # boundary of the true ROA
reference = load_vdp_reference()
sos6 = next(c for c in reference["candidates"] if c["name"] == "sos_deg6")

candidates = {
    "quadratic (linearization)": QuadraticLyapunov.from_linearization(system),
    "SOS degree 6": PolynomialLyapunov.from_terms(sos6["V_terms"], 2),
    "DictGram degree 4": DictGramLyapunov(degree=2, n_iter=200, random_state=0).fit(system),
}

# %%
# Certify each candidate
# ----------------------
# 256 chains per level and a 2% bisection tolerance keep this example fast (the
# defaults are 1024 chains and 1%). A fixed ``random_state`` makes every run
# identical.
rng = np.random.default_rng(0)
X = rng.uniform(-3, 3, size=(20000, 2))
in_roa = system.in_roa(X)

fits = {}
for name, V in candidates.items():
    cert = ROACertifier(sampler=LangevinSampler(n_chains=256),
                        search=BisectionSearch(rtol=0.02), confidence=0.99,
                        random_state=0).fit(system, V)
    fits[name] = cert
    print(f"{name:27s} certified rho = {cert.certified_rho_:8.5g}  "
          f"share of the true ROA = {100 * cert.score(X, in_roa):5.1f}%  "
          f"({len(cert.results_)} levels, {cert.fit_time_:.1f} s)")

# %%
# The certified sets over the true ROA
# ------------------------------------
# Green: the certified set (what :meth:`~roacert.ROACertifier.predict` accepts);
# dashed: the limit cycle; red crosses: counterexamples found at rejected
# levels, states where ``V <= rho`` and ``Vdot >= 0``: exact proofs that those
# levels are too large.
fig, axes = plt.subplots(1, 3, figsize=(15, 5))
for ax, (name, cert) in zip(axes, fits.items(), strict=True):
    plot_certified_region(cert, ax, roa_boundary=cycle, xlim=(-3, 3), ylim=(-3.2, 3.2))
    ax.set_title(f"{name}: {100 * cert.score(X, in_roa):.1f}% of the true ROA")
    ax.legend(loc="lower right", fontsize=8)
fig.tight_layout()

# %%
# How the search got there
# ------------------------
# Each level tried: the largest value of ``Vdot / V`` the chains saw (dots) and
# its upper confidence bound (triangles). A level is certified when the bound
# is below zero; a dot above zero is a counterexample.
fig, ax = plt.subplots(figsize=(7, 4))
plot_bisection(fits["SOS degree 6"], ax)
ax.set_title("bisection trace, SOS degree 6")
fig.tight_layout()
plt.show()
