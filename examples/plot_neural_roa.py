"""
Training a neural candidate towards the region of attraction
============================================================

The quadratic candidate of the linearization certifies a small part of the
region of attraction (ROA) of the reversed Van der Pol oscillator. A
:class:`~roacert.lyapunov.NeuralLyapunov` candidate trained by
:meth:`~roacert.lyapunov.NeuralLyapunov.fit` (simulated cost-to-go labels,
Zubov's equation and rounds of counterexamples from the certifier) certifies
most of it, for ``mu = 1`` and for the stiffer ``mu = 3``.

Training is a heuristic and proves nothing; the certificate of each candidate
is the run of :class:`~roacert.ROACertifier` on it (see :doc:`/certificate`).
To keep this example to a few minutes it trains one round of 500 iterations;
``python -m benchmarks neural_roa`` trains with the defaults and also checks
each certified set by simulating states on its rim.
"""

# %%
# The systems and their true regions of attraction
# ------------------------------------------------
# Each ROA is the inside of the unstable limit cycle; its area comes from
# integrating the cycle (backwards in time) and the shoelace formula.
import matplotlib.pyplot as plt
import numpy as np
import torch

from roacert import ROACertifier
from roacert.ground_truth import van_der_pol_roa_area
from roacert.lyapunov import NeuralLyapunov, QuadraticLyapunov
from roacert.systems import VanDerPol

torch.set_num_threads(1)
cases = []
for mu in (1.0, 3.0):
    system = VanDerPol(mu=mu)
    true_area, _ = van_der_pol_roa_area(mu)
    cases.append((mu, system, true_area, system.limit_cycle(2000)))
    print(f"mu = {mu:g}: true ROA area {true_area:.5f}")

# %%
# Two candidates per system, each certified at confidence 0.99
# ------------------------------------------------------------
# The certified area is counted on a 400 x 400 grid of the certifier's own
# membership test, :meth:`~roacert.ROACertifier.predict`.
fig, axes = plt.subplots(1, 2, figsize=(11, 5.5))
rows = []
for ax, (mu, system, true_area, cycle) in zip(axes, cases, strict=True):
    half = 1.1 * np.abs(cycle).max(0)
    xs, ys = (np.linspace(-half[k], half[k], 400) for k in range(2))
    X1, X2 = np.meshgrid(xs, ys)
    grid = np.stack([X1, X2], -1).reshape(-1, 2)
    cell = (xs[1] - xs[0]) * (ys[1] - ys[0])
    ax.fill(cycle[:, 0], cycle[:, 1], color="0.85", label=f"true ROA (area {true_area:.2f})")
    quad = QuadraticLyapunov.from_linearization(system)
    neural = NeuralLyapunov(dim=2, n_rounds=1, n_iter=500, random_state=0).fit(system)
    for V, color, name in [(quad, "tab:blue", "quadratic"), (neural, "tab:red", "neural")]:
        cert = ROACertifier(confidence=0.99, random_state=0).fit(system, V)
        inside = cert.predict(grid).reshape(X1.shape)
        share = inside.sum() * cell / true_area
        rows.append((mu, name, cert.certified_rho_, share))
        ax.contour(X1, X2, inside.astype(float), levels=[0.5], colors=color)
        ax.plot([], [], color=color, label=f"{name}: {100 * share:.1f}% certified")
    ax.set_xlabel("$x_1$")
    ax.set_ylabel("$x_2$")
    ax.legend(loc="upper right", fontsize=8)
    ax.set_title(f"reversed Van der Pol, mu = {mu:g}")
fig.tight_layout()
plt.show()

print("| mu | candidate | certified level | certified share |")
for mu, name, rho, share in rows:
    print(f"| {mu:g} | {name} | {rho:.4g} | {100 * share:.1f}% |")

# %%
# The certified sets are sublevel sets ``{V <= rho}``: the neural candidate's
# level sets follow the limit cycle, the quadratic's are ellipses. A state just
# inside the neural set's rim can be simulated to check that it converges; the
# benchmark ``python -m benchmarks neural_roa`` does this for 200 states per set.
