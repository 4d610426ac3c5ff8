"""
A neural controller for the inverted pendulum, discretised and certified
========================================================================

The benchmark of the verified neural control literature: the inverted pendulum
(m = 0.15, l = 0.5, b = 0.1, g = 9.81, ``|u| <= 6``) under a small neural
controller, as a discrete-time loop ``x_(k+1) = x_k + dt f(x_k, u(x_k))`` (one
Euler step, ``dt = 0.05``). The controller is trained here to imitate the
saturated LQR law; any ``nn.Module`` would do.

For a map ``F`` the certifier bounds the decrease ratio
``(V(F(x)) - V(x)) / V(x)`` on the sublevel set; the candidate is the quadratic
of the loop's linearization (the discrete Lyapunov equation
``A^T P A - P = -I``). What is proved and what is statistical is in
:doc:`/certificate`. Every certified set is then checked independently
(:func:`roacert.validation.validate_certificate`: simulation from its rim and
inside, and SLSQP on the decrease ratio).
"""

# %%
# Train a controller that imitates the saturated LQR law
# ------------------------------------------------------
import matplotlib.pyplot as plt
import numpy as np
import torch
from torch import nn

from roacert import ROACertifier
from roacert.lyapunov import QuadraticLyapunov
from roacert.systems import ClosedLoop, InvertedPendulum, discretize
from roacert.validation import simulate, validate_certificate

torch.set_num_threads(1)
pendulum = InvertedPendulum()
K = pendulum.lqr_gain()  # continuous-time LQR with the class's weights
U_MAX = float(pendulum.u_max[0])

torch.manual_seed(0)
net = nn.Sequential(nn.Linear(2, 16), nn.Tanh(), nn.Linear(16, 16), nn.Tanh(),
                    nn.Linear(16, 1)).double()


class Controller(nn.Module):
    """``u = net(x) - net(0)``: zero at the origin by construction."""

    def __init__(self, net):
        super().__init__()
        self.net = net

    def forward(self, x):
        return self.net(x) - self.net(torch.zeros_like(x[:1]))


controller = Controller(net)
low, high = np.array([-np.pi, -6.0]), np.array([np.pi, 6.0])
X = torch.as_tensor(low + (high - low) * np.random.default_rng(0).random((4000, 2)))
target = (-X @ torch.as_tensor(K).T).clamp(-U_MAX, U_MAX)
opt = torch.optim.Adam(controller.parameters(), lr=1e-2)
for _ in range(600):
    opt.zero_grad()
    loss = ((controller(X) - target) ** 2).mean()
    loss.backward()
    opt.step()
print(f"imitation loss {loss.item():.2e}")
for p in controller.parameters():
    p.requires_grad_(False)

# %%
# The discrete-time closed loop and its candidate
# -----------------------------------------------
loop = ClosedLoop(pendulum.plant, controller, dim=2, u_min=pendulum.u_min,
                  u_max=pendulum.u_max, u_equilibrium=pendulum.u_equilibrium)
step = discretize(loop, dt=0.05, method="euler")
V = QuadraticLyapunov.from_linearization(step)
cert = ROACertifier(random_state=0).fit(step, V)
print(f"certified level {cert.certified_rho_:.4g} ({len(cert.results_)} levels, "
      f"{cert.fit_time_:.1f} s, confirmed {cert.confirmed_}); {cert.stopped_reason_}")

# %%
# Independent checks
# ------------------
report = validate_certificate(cert, step, V, n_simulate=500, n_starts=16, random_state=0)
print(report.summary())

# %%
# The certified set against the simulated region of attraction
# ------------------------------------------------------------
# States of a grid over the box are iterated by the map; the share of the
# converging ones that the certificate covers is printed.
xs, ys = np.linspace(-3 * np.pi / 2, 3 * np.pi / 2, 181), np.linspace(-10, 10, 161)
G = np.stack(np.meshgrid(xs, ys), -1).reshape(-1, 2)
converged, _ = simulate(step, G)
inside = cert.predict(G)
print(f"certified share of the simulated ROA on the grid: "
      f"{np.sum(inside & converged) / np.sum(converged):.3f}; certified states that "
      f"do not converge: {int(np.sum(inside & ~converged))}")

fig, ax = plt.subplots(figsize=(7, 5))
ax.contourf(xs, ys, converged.reshape(len(ys), len(xs)), levels=[0.5, 1.5],
            colors=["#cfe3f3"])
ax.contour(xs, ys, inside.reshape(len(ys), len(xs)).astype(float), levels=[0.5],
           colors="C3")
ax.plot([], [], color="#cfe3f3", lw=8, label="simulated region of attraction")
ax.plot([], [], color="C3", label=f"certified set, V <= {cert.certified_rho_:.3g}")
ax.set_xlabel(r"$\theta$")
ax.set_ylabel(r"$\dot\theta$")
ax.set_title("pendulum, neural controller, Euler step dt = 0.05")
ax.legend(loc="upper right", fontsize=8)
fig.tight_layout()
plt.show()

# %%
# The quadratic candidate of the linearization is the weak link: the simulated
# region is far larger than its certified ellipse. A candidate trained on this
# loop (:class:`~roacert.lyapunov.NeuralLyapunov`) certifies more with the same
# call.
