"""
A dense high-dimensional system: certificates where SOS gives up
================================================================

Sum-of-squares programs grow combinatorially with the state dimension; the
statistical certificate only needs to evaluate ``f``, ``V`` and their
derivatives on a batch of chains. This example certifies a *dense* nonlinear
system whose exact answer is known in any dimension: the rotated separable cubic
(:class:`~roacert.systems.SeparableCubic`)

.. math:: x = U y, \\qquad \\dot y_i = -a_i y_i + b_i y_i^3,

with a random orthogonal ``U``, so that every coordinate of ``f(x)`` depends on
every coordinate of ``x``. With ``V = |x|^2`` the largest certifiable level is
``rho* = min_i a_i / b_i`` and the true region of attraction is the rotated box
``|y_i| < sqrt(a_i / b_i)``.

**Dimension.** ``N = 200`` here. The scalability benchmark runs sum of squares on
this family at ``N = 2``; at ``N = 10`` its Gram matrix is 285 x 285, and the
dense interior-point system would need about 12 GB, so it is not attempted. The
certifier, with its default sampler, took 4.2–5.6 s at ``N = 200`` on two CPU
cores in four runs (8–10 s for the whole script with its figures), and 25–28 s at
``N = 500`` over four fits (the commits and commands are in a log in git
history, commit 49fa408, file ``benchmarks/results/cubic500_example_times_*.log``;
``python -m benchmarks scalability`` measures the cost against ``N``). On a GPU,
pass ``LangevinSampler(device="cuda")``: nothing else changes.
"""

# %%
# The system and its exact answer
# -------------------------------
import matplotlib.pyplot as plt
import numpy as np

from roacert import BisectionSearch, LangevinSampler, ROACertifier
from roacert.ground_truth import separable_cubic_case
from roacert.plotting import plot_certified_region, plot_projection

N = 200
case = separable_cubic_case(N, random_state=0)
system, V = case.system, case.V
print(f"N = {N}: exact largest level rho* = {case.rho_star:.5g}")

# %%
# Certify
# -------
# The default sampler (1024 chains), 99.99% confidence, and the default bisection
# from ``rho = 1``; ``verbose=True`` prints one line per level.
cert = ROACertifier(sampler=LangevinSampler(), search=BisectionSearch(), confidence=0.9999,
                    verbose=True, random_state=0).fit(system, V)
cr = cert.certificate_
print(f"certified rho = {cert.certified_rho_:.5g} ({cert.certified_rho_ / case.rho_star:.1%} "
      f"of rho*), {len(cert.results_)} levels in {cert.fit_time_:.1f} s")
if cr is not None:
    exact = case.exact("sublevel", cert.certified_rho_)
    print(f"upper bound of sup Vdot/V: {cr.upper_bound:.6g}, exact {exact:.6g}")


# %%
# A slice through the origin, and the counterexamples
# ---------------------------------------------------
# Left: the certified set (a ball, since ``V = |x|^2``) and the true region of
# attraction on the plane of the first two coordinates; the counterexamples
# found at rejected levels are drawn projected onto that plane, so they may
# fall inside the disc. Right: the same counterexamples in the rotated
# coordinates ``y = U^T x`` of the two narrowest sides of the true box
# ``|y_i| < sqrt(a_i / b_i)``. The counterexamples of the levels just above
# ``rho*`` sit just past the narrowest side, the one that limits the certified
# level; those of much larger levels (lighter colours) may leave the box through
# a side not drawn here.
def in_true_roa(X):
    """Exact membership: ``|y_i| < sqrt(a_i / b_i)`` with ``y = U^T x``."""
    Y = np.asarray(X) @ system.U
    return np.all(np.abs(Y) < np.sqrt(system.a / system.b), axis=1)


half = np.sqrt(system.a / system.b)  # half-widths of the true box in y
r = 2.2 * np.sqrt(case.rho_star)
fig, (ax0, ax1) = plt.subplots(1, 2, figsize=(12, 5))
plot_certified_region(cert, ax0, true_roa=in_true_roa, n_grid=150, xlim=(-r, r),
                      ylim=(-r, r))
ax0.legend(loc="lower right", fontsize=8)
found = np.array([res.counterexample for res in cert.results_
                  if res.counterexample is not None])
i, j = np.argsort(half)[:2]  # the two narrowest sides
if found.size:
    Y = found @ system.U
    plot_projection(Y, ax1, dims=(i, j), values=np.linalg.norm(found, axis=1),
                    label="counterexamples (colour: |x|)")
    ax1.add_patch(plt.Rectangle((-half[i], -half[j]), 2 * half[i], 2 * half[j], fill=False,
                                ls="--", color="k", label="true ROA (rotated box)"))
    ax1.set_xlabel(f"$y_{{{i + 1}}}$ (narrowest side)")
    ax1.set_ylabel(f"$y_{{{j + 1}}}$ (second narrowest)")
    ax1.legend(fontsize=8, loc="upper left")
    ax1.set_aspect("equal")
    ax1.set_title("counterexamples in rotated coordinates", fontsize=10)
fig.tight_layout()
plt.show()
