"""
Certifying a torch ``nn.Module``: an inverted pendulum with a neural controller
===============================================================================

Any torch callable with an integer attribute ``dim`` is a system for roacert,
so a closed loop written as an :class:`torch.nn.Module` is certified as it is:
Lie derivatives come from autograd through the network.

The plant is an inverted pendulum, ``theta'' = sin(theta) - b theta' + u``,
with the state ``x = (theta, theta')`` and the upright position at the origin.
The controller is an LQR gain plus a small multilayer perceptron (weights fixed by
a seed), shifted so that ``u(0) = 0``, and saturated at ``|u| <= u_max``: the
saturation is what makes the region of attraction bounded. The candidate is
written by the user: the quadratic of the linearization of the closed loop,
:meth:`QuadraticLyapunov.from_linearization
<roacert.lyapunov.QuadraticLyapunov.from_linearization>`.

The true region of attraction is not known in closed form; we estimate it by
simulating the closed loop from a grid of states (batched RK4 in torch) and draw
its boundary over the certified set.
"""

# %%
# The closed loop as an ``nn.Module``
# -----------------------------------
import matplotlib.pyplot as plt
import numpy as np
import scipy.linalg
import torch
from torch import nn

from roacert import BisectionSearch, LangevinSampler, ROACertifier
from roacert.lyapunov import QuadraticLyapunov
from roacert.plotting import plot_bisection, plot_certified_region

DAMPING, U_MAX = 0.1, 1.5


class NeuralController(nn.Module):
    """``u = u_max tanh((-K x + mlp(x) - mlp(0)) / u_max)``."""

    def __init__(self, K, hidden=16, seed=0):
        super().__init__()
        gen = torch.Generator().manual_seed(seed)
        self.register_buffer("K", torch.as_tensor(K, dtype=torch.float64))
        self.mlp = nn.Sequential(nn.Linear(2, hidden), nn.Tanh(), nn.Linear(hidden, 1))
        with torch.no_grad():  # fixed, seeded weights (small: the LQR part dominates)
            for p in self.mlp.parameters():
                p.copy_(0.3 * torch.randn(p.shape, generator=gen))
        self.double()

    def forward(self, x):
        raw = -x @ self.K.T + self.mlp(x) - self.mlp(torch.zeros_like(x[:1]))
        return U_MAX * torch.tanh(raw / U_MAX)


class InvertedPendulum(nn.Module):
    """Closed-loop vector field ``(batch, 2) -> (batch, 2)``."""

    dim = 2

    def __init__(self, controller):
        super().__init__()
        self.controller = controller

    def forward(self, x):
        theta, omega = x[:, 0], x[:, 1]
        u = self.controller(x)[:, 0]
        return torch.stack([omega, torch.sin(theta) - DAMPING * omega + u], dim=1)


# LQR gain of the linearization theta'' = theta - b theta' + u
A = np.array([[0.0, 1.0], [1.0, -DAMPING]])
B = np.array([[0.0], [1.0]])
S = scipy.linalg.solve_continuous_are(A, B, np.eye(2), np.eye(1))
K = B.T @ S
system = InvertedPendulum(NeuralController(K, seed=0))
print("closed loop f(0) =", system(torch.zeros(1, 2, dtype=torch.float64)).detach().numpy())

# %%
# A user-written candidate, and the certificate
# ---------------------------------------------
V = QuadraticLyapunov.from_linearization(system)  # A_cl^T P + P A_cl = -I
cert = ROACertifier(sampler=LangevinSampler(n_chains=128),
                    search=BisectionSearch(rtol=0.03), random_state=0).fit(system, V)
cr = cert.certificate_
print(f"certified level rho = {cert.certified_rho_:.4g}; "
      f"0.99 upper bound of sup Vdot/V = {cr.upper_bound:.4g} ({len(cert.results_)} levels, "
      f"{cert.fit_time_:.1f} s)")


# %%
# The region of attraction by simulation
# --------------------------------------
def converges(X, t_end=12.0, dt=0.04):
    """Whether each state reaches a small ball around the origin (batched RK4)."""
    x = torch.as_tensor(X, dtype=torch.float64)
    with torch.no_grad():
        for _ in range(int(t_end / dt)):
            k1 = system(x)
            k2 = system(x + 0.5 * dt * k1)
            k3 = system(x + 0.5 * dt * k2)
            k4 = system(x + dt * k3)
            x = (x + dt / 6.0 * (k1 + 2 * k2 + 2 * k3 + k4)).clamp(-50, 50)
    return (torch.linalg.vector_norm(x, dim=1) < 1e-2).numpy()


fig, (ax0, ax1) = plt.subplots(1, 2, figsize=(12, 5))
plot_certified_region(cert, ax0, xlim=(-6, 6), ylim=(-6, 6), n_grid=100,
                      true_roa=converges)
ax0.set_xlabel(r"$\theta$")
ax0.set_ylabel(r"$\dot\theta$")
ax0.set_title("certified set and simulated region of attraction")
ax0.legend(loc="lower right", fontsize=8)
plot_bisection(cert, ax1)
ax1.set_title("levels tried")
fig.tight_layout()
plt.show()

# %%
# The certified ellipse is a small part of the simulated region: the quadratic
# of the linearization ignores the nonlinearity and the saturation; the
# counterexamples show where it stops decreasing. A richer candidate (for
# instance a :class:`~roacert.lyapunov.DictGramLyapunov` trained on this closed
# loop) can certify more, with the same code.
#
# The certificate is about this network with these weights, evaluated in
# float64: retrain or quantise the controller and it must be certified again.
# ``cert.to_json("pendulum.json")`` keeps an audit record of it.
