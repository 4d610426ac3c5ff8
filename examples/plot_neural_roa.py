"""
Training a neural candidate towards the region of attraction
============================================================

The quadratic candidate of the linearization certifies less than half of the
region of attraction (ROA) of the reversed Van der Pol oscillator. A
:class:`~roacert.lyapunov.NeuralLyapunov` candidate trained by
:meth:`~roacert.lyapunov.NeuralLyapunov.fit` (simulated cost-to-go labels,
Zubov's equation and rounds of counterexamples from the certifier) certifies
most of it.

Training is a heuristic and proves nothing; the certificate of each candidate
is the run of :class:`~roacert.ROACertifier` on it (see :doc:`/certificate`).
"""

# %%
# The system and its true region of attraction
# --------------------------------------------
# The ROA is the inside of the unstable limit cycle; its area comes from
# integrating the cycle (backwards in time) and the shoelace formula.
import matplotlib.pyplot as plt
import numpy as np
import torch

from roacert import ROACertifier
from roacert.ground_truth import van_der_pol_roa_area
from roacert.lyapunov import NeuralLyapunov, QuadraticLyapunov
from roacert.systems import VanDerPol

torch.set_num_threads(1)
system = VanDerPol(mu=1.0)
true_area, _ = van_der_pol_roa_area(1.0)
cycle = system.limit_cycle(2000)
print(f"true ROA area {true_area:.5f}")

# %%
# Two candidates, each certified at confidence 0.99
# -------------------------------------------------
quad = QuadraticLyapunov.from_linearization(system)
cert_quad = ROACertifier(confidence=0.99, random_state=0).fit(system, quad)

neural = NeuralLyapunov(dim=2, random_state=0, verbose=1).fit(system)
print(neural.history_[["round", "certified_rho", "certified_share", "time_s"]])
cert_neural = ROACertifier(confidence=0.99, random_state=0).fit(system, neural)

# %%
# Certified areas on a fine grid
# ------------------------------
xs, ys = np.linspace(-2.6, 2.6, 400), np.linspace(-3.3, 3.3, 400)
X1, X2 = np.meshgrid(xs, ys)
grid = torch.as_tensor(np.stack([X1, X2], -1).reshape(-1, 2))
cell = (xs[1] - xs[0]) * (ys[1] - ys[0])
fig, ax = plt.subplots(figsize=(6, 6))
ax.fill(cycle[:, 0], cycle[:, 1], color="0.85", label=f"true ROA ({true_area:.2f})")
for V, cert, color, name in [(quad, cert_quad, "tab:blue", "quadratic"),
                             (neural, cert_neural, "tab:red", "neural")]:
    with torch.no_grad():
        values = V(grid).numpy().reshape(X1.shape)
    share = (values <= cert.certified_rho_).sum() * cell / true_area
    ax.contour(X1, X2, values, levels=[cert.certified_rho_], colors=color)
    ax.plot([], [], color=color, label=f"{name}: {100 * share:.1f}% certified")
ax.set_xlabel("$x_1$")
ax.set_ylabel("$x_2$")
ax.legend(loc="upper right", fontsize=8)
ax.set_title("reversed Van der Pol, mu = 1")
plt.show()

# %%
# The certified sets are sublevel sets ``{V <= rho}``: the neural candidate's
# level sets follow the limit cycle, the quadratic's are ellipses. A state just
# inside the neural set's rim can be simulated to check that it converges; the
# benchmark ``python -m benchmarks neural_roa`` does this for 200 states per set.
