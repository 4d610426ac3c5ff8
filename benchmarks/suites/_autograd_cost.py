"""What the autograd path costs against the structured one on a small 2-D problem (part
``autograd-cost``).

The softening Duffing oscillator ``dx1/dt = x2, dx2/dt = -x1 + x1^3 - 0.5 x2`` with
the quadratic candidate of its linearization (the quadratic path) and with
``V = x^T P x + 0.1 (g(x) - g(0))^2``, ``g`` a seeded 2-8-1 tanh network in float64 (a
black box: the autograd path). Each fit runs 256 chains at the default 0.99; the
table gives the time of every level and the fit's wall time.

A part of the throughput suite::

    python -m benchmarks throughput --parts autograd-cost
"""

import time

import numpy as np
import torch

from benchmarks._metrics import emit
from roacert import LangevinSampler, ROACertifier
from roacert.lyapunov import QuadraticLyapunov
from roacert.systems import ODESystem


def duffing(x):
    return torch.stack([x[:, 1], -x[:, 0] + x[:, 0] ** 3 - 0.5 * x[:, 1]], dim=1)


class NeuralV(torch.nn.Module):
    def __init__(self, P):
        super().__init__()
        torch.manual_seed(0)
        self.register_buffer("P", torch.as_tensor(np.array(P)))
        self.mlp = torch.nn.Sequential(torch.nn.Linear(2, 8), torch.nn.Tanh(),
                                       torch.nn.Linear(8, 1))

    def forward(self, x):
        g = self.mlp(x)[:, 0] - self.mlp(torch.zeros_like(x[:1]))[:, 0]
        return torch.einsum("bi,ij,bj->b", x, self.P.to(x.dtype), x) + 0.1 * g ** 2


def autograd_cost():
    system = ODESystem(duffing, dim=2)
    Vq = QuadraticLyapunov.from_linearization(system)
    for name, V in (("quadratic", Vq), ("quadratic + tanh net", NeuralV(Vq.P).double())):
        cert = ROACertifier(sampler=LangevinSampler(n_chains=256), random_state=0)
        t0 = time.perf_counter()
        cert.fit(system, V)
        wall = time.perf_counter() - t0
        h = cert.history_
        ok = h[h.status == "certified"].time_s.to_numpy()
        emit(f"autograd-cost fit time | {name}", wall, "s")
        emit(f"autograd-cost median certified level time | {name}", np.median(ok), "s")
        print(f"{name:>22}: rho {cert.certified_rho_:.6g}, fit {wall:.1f} s, "
              f"{len(h)} levels; certified levels {np.min(ok):.2f}-{np.max(ok):.2f} s each "
              f"({len(ok)})")

