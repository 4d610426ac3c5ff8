"""Projected stochastic gradient Langevin dynamics (PSGLD) on a region."""

from __future__ import annotations

from dataclasses import dataclass, field
from numbers import Integral, Real

import numpy as np
import torch
from sklearn.base import BaseEstimator
from sklearn.utils import check_random_state
from sklearn.utils._param_validation import Interval, StrOptions

from roacert._region import resolve_dtype

__all__ = ["LangevinSampler", "SampleResult"]


@dataclass
class SampleResult:
    """What a sampler run on one region produced.

    Attributes
    ----------
    values : ndarray of shape (n_chains,)
        Each chain's result, the value the tail statistics see: the monitored
        quantity at a small random perturbation of the chain's best state (see
        ``dither`` in :class:`LangevinSampler`), or its best value when
        ``dither=0``. Chains are independent, so these values are i.i.d.
    local_maxima : ndarray of shape (n_chains,)
        Each chain's best value along its own trajectory (after polishing, the
        height of the local maximum it reached).
    states : ndarray of shape (n_chains, dim)
        The states (original coordinates) where those best values were reached.
    max_observed : float
        Largest monitored value evaluated anywhere.
    argmax_state : ndarray of shape (dim,)
    counterexample : ndarray of shape (dim,) or None
        A state with ``0 < V(x) <= rho`` and ``Vdot(x) >= 0``, re-checked in float64.
    n_steps_run : int
        Steps actually run (smaller than planned after an early exit).
    n_evaluations : int
        Number of evaluations of the monitored quantity (chains x steps).
    diagnostics : dict
        Scale estimates and geometry counters.
    """

    values: np.ndarray
    local_maxima: np.ndarray
    states: np.ndarray
    max_observed: float
    argmax_state: np.ndarray
    counterexample: np.ndarray | None
    n_steps_run: int
    n_evaluations: int
    diagnostics: dict = field(default_factory=dict)


class LangevinSampler(BaseEstimator):
    """Batched projected Langevin chains that climb the monitored quantity.

    Implements the paper's PSGLD update (eq. 2, Algorithm 1)

    ``y <- Retract(y + eta * Proj(grad q(y)) + sqrt(2 T eta) * Proj(xi))``

    on all chains at once, followed by an annealing of the temperature to zero and a
    greedy polishing phase so that chain end-values sit at local maxima.

    Parameters
    ----------
    n_chains : int, default=1024
        Number of independent chains. Each chain contributes one value.
    n_steps : int, default=300
        Langevin steps; the temperature decreases linearly from ``temperature``
        to zero over them.
    step_size : float, default=0.02
        ``eta``, in normalised units: coordinates are divided by the radius of the
        region and the monitored quantity by its spread over the start points, so
        one step moves a chain by about ``step_size`` times the region's radius.
    temperature : float, default=0.05
        Initial temperature per degree of freedom, in the same normalised units
        (the Gibbs law ``exp(q / T)`` uses ``T = temperature / d`` so that the
        optimality gap ``(T/2) chi2_d`` does not grow with the dimension ``d``).
    n_polish_steps : int, default=1000
        Largest number of greedy ascent steps after the Langevin phase, with a
        per-chain step that grows on success and halves on failure (monotone,
        scale free). Stops early once no chain gains more than ``1e-13`` of the
        monitored quantity's scale in 25 steps among the chains in the top decile
        (those the tail bound reads).
    grad_clip : float, default=10.0
        Largest norm of a chain's normalised gradient.
    reseed_every : int or None, default=None
        Every ``reseed_every`` Langevin steps, each chain independently restarts
        from a fresh start with probability ``reseed_prob`` (it keeps its best value
        so far). Decisions are per chain, so chains stay independent.
    reseed_prob : float, default=0.1
    dither : float or "auto", default="auto"
        Size, relative to the region's radius, of the one random perturbation
        (projected onto the region's tangent cone, then retracted) drawn around each
        chain's best state after polishing; the chain's result is the monitored
        value there. Polished chains end *on* local maxima, so their values are
        atoms that no continuous tail law fits; the perturbation turns each into a
        continuous law whose right endpoint is still the local maximum (the
        perturbation can land on it) with the power-law tail ``eps^a``,
        ``a <= (d + 1) / 2``, that the order-statistic bound assumes. The price is
        a bias of the bound of order ``dither**2`` times the curvature.
        ``"auto"`` is 1e-3 for float64 and 3e-2 for float32 (the values must stay
        resolvable in the dtype); ``0`` reports the polished values themselves.
    precondition : bool, default=True
        Whiten by the Hessian of ``V`` at the origin, making level sets near-spheres.
    dtype : {"float64", "float32"}, default="float64"
    device : str, default="cpu"
    random_state : int, RandomState instance or None, default=None
        Seeds a local :class:`torch.Generator`; the global torch seed is never touched.

    Notes
    -----
    The per-chain result is the largest value a chain evaluated, a function of that
    chain's own noise only: results of different chains are independent and
    identically distributed, which is what block maxima need. Any evaluated state
    with ``q >= 0`` is re-checked exactly and returned as a counterexample at once.
    """

    _parameter_constraints = {
        "n_chains": [Interval(Integral, 1, None, closed="left")],
        "n_steps": [Interval(Integral, 0, None, closed="left")],
        "step_size": [Interval(Real, 0, None, closed="neither")],
        "temperature": [Interval(Real, 0, None, closed="left")],
        "n_polish_steps": [Interval(Integral, 0, None, closed="left")],
        "grad_clip": [Interval(Real, 0, None, closed="neither")],
        "reseed_every": [Interval(Integral, 1, None, closed="left"), None],
        "reseed_prob": [Interval(Real, 0, 1, closed="both")],
        "dither": [Interval(Real, 0, None, closed="left"), StrOptions({"auto"})],
        "precondition": ["boolean"],
        "dtype": [StrOptions({"float64", "float32"})],
        "device": [str, torch.device],
        "random_state": ["random_state"],
    }

    def __init__(self, *, n_chains=1024, n_steps=300, step_size=0.02, temperature=0.05,
                 n_polish_steps=1000, grad_clip=10.0, reseed_every=None, reseed_prob=0.1,
                 dither="auto", precondition=True, dtype="float64", device="cpu", random_state=None):
        self.n_chains = n_chains
        self.n_steps = n_steps
        self.step_size = step_size
        self.temperature = temperature
        self.n_polish_steps = n_polish_steps
        self.grad_clip = grad_clip
        self.reseed_every = reseed_every
        self.reseed_prob = reseed_prob
        self.dither = dither
        self.precondition = precondition
        self.dtype = dtype
        self.device = device
        self.random_state = random_state

    def _generator(self):
        seed = check_random_state(self.random_state).randint(np.iinfo(np.int32).max)
        gen = torch.Generator(device=torch.device(self.device))
        gen.manual_seed(int(seed))
        return gen

    def _dither(self):
        if self.dither == "auto":
            return 3e-2 if self.dtype == "float32" else 1e-3
        return float(self.dither)

    @property
    def torch_dtype(self):
        """The torch dtype of the chains."""
        return resolve_dtype(self.dtype)

    def sample(self, region, *, stop_on_counterexample=True):
        """Run all chains on ``region`` and return a :class:`SampleResult`.

        Parameters
        ----------
        region : Region
            Built with this sampler's dtype and device.
        stop_on_counterexample : bool, default=True
            Stop at the first verified counterexample.
        """
        self._validate_params()
        gen = self._generator()
        n, dim = self.n_chains, region.dim
        y = region.starts(n, gen)
        q, g, v, nrm = region.evaluate(y)

        # scale-free units: radius of the region and spread of q at the starts
        radius = float(torch.median(torch.linalg.vector_norm(y, dim=1)))
        lo, hi = torch.quantile(q, torch.tensor([0.1, 0.9], dtype=q.dtype, device=q.device))
        q_scale = float(hi - lo)
        if not np.isfinite(q_scale) or q_scale <= 0:
            q_scale = max(float(torch.abs(q).median()), 1e-300)
        gscale = radius / q_scale
        dof = max(region.manifold_dim, 1)

        best_q = q.clone()
        best_y = y.clone()
        state = {"max": float(q.max()), "arg": y[int(torch.argmax(q))].clone(),
                 "evals": n, "cex": None}

        def record(q_new, y_new):
            improved = q_new > best_q
            best_q[improved] = q_new[improved]
            best_y[improved] = y_new[improved]
            m = int(torch.argmax(q_new))
            if float(q_new[m]) > state["max"]:
                state["max"] = float(q_new[m])
                state["arg"] = y_new[m].clone()
            state["evals"] += q_new.shape[0]
            if float(q_new[m]) >= 0 and state["cex"] is None:
                for idx in torch.nonzero(q_new >= 0)[:8, 0]:
                    x_cex = region.verify_counterexample(y_new[idx])
                    if x_cex is not None:
                        state["cex"] = x_cex
                        break
            return state["cex"] is not None and stop_on_counterexample

        def clipped_direction(grad):
            d = grad * gscale
            norm = torch.linalg.vector_norm(d, dim=1, keepdim=True)
            return d * torch.clamp(self.grad_clip / norm.clamp(min=1e-300), max=1.0)

        stopped = record(q, y)
        steps_run = 0
        eta = self.step_size
        # ---- Langevin phase with linear annealing to zero temperature
        for k in range(self.n_steps):
            if stopped:
                break
            temp = self.temperature * (1.0 - k / max(self.n_steps, 1)) / dof
            drift = region.project(clipped_direction(g), v, nrm) * (radius * eta)
            noise = torch.randn(n, dim, generator=gen, dtype=y.dtype, device=y.device)
            noise = region.project(noise, v, nrm) * (radius * np.sqrt(2.0 * temp * eta))
            y = region.retract(y + drift + noise)
            if self.reseed_every and (k + 1) % self.reseed_every == 0 and k + 1 < self.n_steps:
                flip = torch.rand(n, generator=gen, dtype=y.dtype, device=y.device)
                flip = flip < self.reseed_prob
                if torch.any(flip):
                    y[flip] = region.starts(int(flip.sum()), gen)
            q, g, v, nrm = region.evaluate(y)
            stopped = record(q, y)
            steps_run += 1

        # ---- greedy polishing from each chain's best state, per-chain step size
        y, q = best_y.clone(), best_q.clone()
        if self.n_polish_steps and not stopped:
            q, g, v, nrm = region.evaluate(y)
        h = torch.full((n,), eta, dtype=y.dtype, device=y.device)
        q_check = q.clone()
        for i in range(self.n_polish_steps):
            if stopped:
                break
            d = region.project(clipped_direction(g), v, nrm)
            y_try = region.retract(y + d * (radius * h)[:, None])
            q_try, g_try, v_try, n_try = region.evaluate(y_try)
            stopped = record(q_try, y_try)
            ok = q_try > q
            y = torch.where(ok[:, None], y_try, y)
            q = torch.where(ok, q_try, q)
            g = torch.where(ok[:, None], g_try, g)
            v = torch.where(ok, v_try, v)
            nrm = torch.where(ok[:, None], n_try, nrm)
            h = torch.where(ok, torch.clamp(h * 1.5, max=1.0), h * 0.5)
            steps_run += 1
            if torch.all(h < 1e-12):
                break
            if (i + 1) % 25 == 0:
                # converged: no chain of the top decile (the ones the tail bound
                # reads) gained more than 1e-13 of the scale in the last 25 steps
                top = q >= torch.quantile(q, 0.9)
                if float((q - q_check)[top].max()) <= 1e-13 * q_scale:
                    break
                q_check = q.clone()

        # ---- dither: one perturbation of each chain's best state (see `dither`)
        values_t = best_q
        dither = self._dither()
        if dither > 0 and not stopped:
            _, _, v_b, n_b = region.evaluate(best_y)
            z = torch.randn(n, dim, generator=gen, dtype=y.dtype, device=y.device)
            z = region.project(z, v_b, n_b)
            z = z * (dither * radius / np.sqrt(dof))
            y_d = region.retract(best_y + z)
            values_t, _, _, _ = region.evaluate(y_d, need_grad=False)
            stopped = record(values_t, y_d)

        values = values_t.detach().cpu().numpy().astype(float)
        local_maxima = best_q.detach().cpu().numpy().astype(float)
        states = region.to_x(best_y).detach().cpu().numpy().astype(float)
        return SampleResult(
            values=values,
            local_maxima=local_maxima,
            states=states,
            max_observed=float(state["max"]),
            argmax_state=region.to_x(state["arg"][None, :])[0].detach().cpu().numpy(),
            counterexample=state["cex"],
            n_steps_run=steps_run,
            n_evaluations=int(state["evals"]),
            diagnostics={"radius": radius, "q_scale": q_scale,
                         "n_non_star_rays": region.n_non_star_rays},
        )
