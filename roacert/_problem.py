"""The problem a fit works on: checks of the steps, system and candidate, and the linearization.

Everything here is level-independent: the level's geometry is the :class:`Region`
of :func:`prepare_problem`, copied to each level with :meth:`Region.at_level`.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass
from numbers import Integral

import numpy as np
import torch

from roacert._region import (
    Domain,
    Region,
    _hessian_at_origin,
    degree_one_core,
    linearization_directions,
    local_degree,
    preconditioner,
    resolve_dtype,
)
from roacert.exceptions import (
    NonFiniteValueError,
    NotAnEquilibriumError,
    NotPositiveDefiniteError,
    RoacertError,
    SystemShapeError,
)
from roacert.systems._checks import (
    EQUILIBRIUM_ATOL,
    _definite_with_margin,
    check_hurwitz,
    check_schur,
    jacobian_at_origin,
    lyapunov_proves_hurwitz,
    lyapunov_proves_schur,
)
from roacert.systems._discrete import is_discrete
from roacert.tail._bounds import MIN_BLOCK_MAXIMA

__all__ = ["Linearization", "Problem", "prepare_problem", "check_problem",
           "check_block_count"]


def dtype_of(sampler):
    """The torch dtype the sampler computes in (float64 when it does not say)."""
    return resolve_dtype(getattr(sampler, "dtype", "float64"))


def device_of(sampler):
    """The device the sampler computes on ("cpu" when it does not say)."""
    return getattr(sampler, "device", "cpu")


def chains_and_block(sampler, blocks):
    """``(n_chains, block_size)`` of the steps, ``None`` for what a step does not say."""
    n = sampler.get_params().get("n_chains") if hasattr(sampler, "get_params") else None
    size = (blocks.get_params().get("block_size") if hasattr(blocks, "get_params")
            else None)
    return n, size


def k_order(tail):
    """The tail estimator's ``k_order`` when it is an int, else None."""
    k = tail.get_params().get("k_order") if hasattr(tail, "get_params") else None
    return int(k) if isinstance(k, Integral) and not isinstance(k, bool) else None


def check_block_count(sampler, blocks, tail=None):
    """Refuse, before any work, a sampler too small for the tail bound."""
    n, size = chains_and_block(sampler, blocks)
    if not isinstance(n, Integral) or not isinstance(size, Integral):
        return
    if n < 1 or size < 1 or n < size:
        return  # the steps' own errors (raised at the first level) say what is wrong
    if n // size < MIN_BLOCK_MAXIMA:
        raise ValueError(
            f"n_chains={n} with block_size={size} gives {n // size} block maxima; the "
            f"tail bound needs at least {MIN_BLOCK_MAXIMA}: use n_chains >= "
            f"{MIN_BLOCK_MAXIMA * size} (the default is 1024) or a smaller block_size.")
    k = k_order(tail)
    if k is not None and k > n // size:
        raise ValueError(
            f"tail_estimator k_order={k} exceeds the {n // size} block maxima of "
            f"n_chains={n} with block_size={size}: use n_chains >= {k * size} or a "
            "smaller k_order.")


def call_user(name, fn, x):
    """``fn(x)``, with a user's error turned into one naming ``name`` and the input."""
    try:
        return fn(x)
    except RoacertError:
        raise
    except Exception as exc:
        what = (f"a {tuple(x.shape)} {x.dtype} batch" if isinstance(x, torch.Tensor)
                else "the system (the Jacobian at the origin, float64)")
        hint = ""
        if "dtype" in str(exc) or "Double" in str(exc) or "Float" in str(exc):
            hint = (" (roacert evaluates f and V in float64 for the checks at the origin "
                    "and the counterexamples, and in the sampler's dtype: a "
                    "torch.nn.Module must accept both, e.g. module.double() and "
                    "x.to(weight.dtype))")
        elif name == "V" and isinstance(x, torch.Tensor) and x.dim() == 2:
            # the batch's width is the system's dim: a V of another dimension fails
            # here although the mistake is usually the system's dim
            hint = (f" (the batch's width is the system's dim = {x.shape[1]}: check "
                    "that system.dim is the state dimension, the one V is defined on)")
        raise SystemShapeError(
            f"{name} failed on {what}: {type(exc).__name__}: {exc}{hint}") from exc


def check_problem(system, V, dtype, device):
    """Check the shapes, dtypes, equilibrium and candidate; ``(dim, Jacobian at 0)``."""
    dim = getattr(system, "dim", None)
    if not isinstance(dim, (int, np.integer)) or isinstance(dim, bool) or dim < 1:
        raise SystemShapeError(
            f"system must have a positive int attribute `dim`, got {dim!r}"
        )
    dim = int(dim)
    zero = torch.zeros(1, dim, dtype=dtype, device=device)
    probe = torch.full((3, dim), 0.1, dtype=dtype, device=device)
    probe[1] *= -1.0
    probe[2, ::2] *= -3.0
    with torch.no_grad():
        f0 = call_user("system", system, zero)
        fp = call_user("system", system, probe)
        v0 = call_user("V", V, zero)
        vp = call_user("V", V, probe)
        if dtype != torch.float64:
            # the checks at the origin and the counterexamples use float64 too
            p64 = probe.double()
            call_user("system", system, p64)
            call_user("V", V, p64)
    for name, out, x, trailing in (("system", fp, probe, (dim,)), ("V", vp, probe, ())):
        if not isinstance(out, torch.Tensor):
            raise SystemShapeError(
                f"{name} must return a torch tensor, got {type(out).__name__}")
        if tuple(out.shape) != (x.shape[0],) + trailing:
            raise SystemShapeError(
                f"{name} returned shape {tuple(out.shape)} for a batch of shape "
                f"{tuple(x.shape)}; expected {(x.shape[0],) + trailing}")
        if out.dtype != x.dtype:
            raise SystemShapeError(
                f"{name} returned {out.dtype} for a {x.dtype} batch: it must compute in "
                "the dtype of its input (roacert evaluates in float64 and in the "
                "sampler's dtype; convert a torch.nn.Module with .double() and cast its "
                "input, e.g. x.to(weight.dtype), or return out.to(x.dtype))")
    f0 = f0.detach().double().cpu().numpy().ravel()
    if not np.all(np.isfinite(f0)) or np.max(np.abs(f0)) > EQUILIBRIUM_ATOL:
        if is_discrete(system):
            raise NotAnEquilibriumError(
                f"F(0) = {np.array2string(f0, precision=3)} is not zero: the origin must "
                "be a fixed point of the map. Shift the state so that the fixed point is "
                "at the origin.")
        raise NotAnEquilibriumError(
            f"f(0) = {np.array2string(f0, precision=3)} is not zero: the origin must be an"
            " equilibrium. Shift the state so that the equilibrium is at the origin."
        )
    v0 = float(v0.reshape(-1)[0])
    if not np.isfinite(v0) or abs(v0) > 1e-12:
        raise NotPositiveDefiniteError(
            f"V(0) = {v0:.3g}; a Lyapunov candidate must vanish at the origin."
        )
    vp = vp.detach().double().cpu().numpy()
    if not np.all(np.isfinite(vp)):
        raise NonFiniteValueError(f"V returned {vp} at the probe states {probe.tolist()}.")
    if np.any(vp <= 0):
        bad = probe[int(np.argmin(vp))].tolist()
        raise NotPositiveDefiniteError(
            f"V(x) = {vp.min():.3g} <= 0 at x = {bad} != 0: a Lyapunov candidate must be "
            "positive away from the origin.")
    A = call_user("system", functools.partial(jacobian_at_origin, device=device), system)
    if not np.any(A):
        x = torch.full((1, dim), 0.1, dtype=torch.float64, device=device,
                       requires_grad=True)
        out = call_user("system", system, x)
        if not out.requires_grad:
            raise SystemShapeError(
                "system's output does not depend on its input through autograd (its "
                "Jacobian at the origin is zero and its output has no gradient): do "
                "not detach, convert to numpy, or wrap in torch.no_grad() inside f")
    return dim, A


@dataclass(frozen=True, eq=False)
class Linearization:
    """The problem at the origin, from which the level-independent geometry is built.

    Attributes
    ----------
    A : ndarray of shape (dim, dim)
        Jacobian of ``f`` at the origin.
    H : ndarray of shape (dim, dim) or None
        Hessian of ``V`` at the origin (None where it is not available).
    transform : ndarray of shape (dim, dim) or None
        The whitening of the chains' coordinates (None: not preconditioned).
    core : tuple (rate, direction, scale) or None
        Where ``H`` is positive definite: the limit of the monitored ratio at the
        origin along the linearization's top direction (a lower bound of the
        supremum on every sublevel set; ``kappa`` included), that direction, and
        the largest such limit in absolute value. The ratio is ``Vdot / V`` for a
        vector field (pencil ``(A^T P + P A, P)``) and ``(V(F(x)) - V(x)) / V(x)``
        for a map (pencil ``(A^T P A - P, P)``), with ``P = H / 2``.
        For a ``V`` of local degree 1 with a declared local norm ``n``: the
        logarithmic norm of ``A`` for ``n`` (a map: its induced norm minus 1), a
        direction along which the limit approaches it, and the largest vertex
        rate in absolute value.
    directions : ndarray of shape (n_directions, dim) or None
        The linearization's stationary directions, the sampler's seed rays (None
        when the sampler does not ask for them).
    degree : {1, 2} or None
        V's local degree of homogeneity at the origin (declared or estimated);
        for degree 1 the core is the logarithmic norm of ``A`` for ``V``'s local
        norm (:mod:`roacert._region._homogeneous`).
    """

    A: np.ndarray
    H: np.ndarray | None
    transform: np.ndarray | None
    core: tuple | None
    directions: np.ndarray | None
    degree: int | None = None

    @classmethod
    def at_origin(cls, V, dim, A, *, device, precondition=True, seeded=False,
                  discrete=False, kappa=0.0):
        """Hessian, stability check, whitening, core limit and seed directions.

        Raises the error of :func:`~roacert.systems.check_hurwitz` (a map:
        :func:`~roacert.systems.check_schur`) when the linearization is not
        asymptotically stable (nothing to certify).
        """
        H = _hessian_at_origin(V, dim, device=device)
        # an unstable or marginal linearization leaves nothing to certify; V's
        # Hessian usually proves stability by Lyapunov's inequality at a sixth of
        # the cost of the eigenvalues (seconds at N in the thousands)
        proves, check = ((lyapunov_proves_schur, check_schur) if discrete
                         else (lyapunov_proves_hurwitz, check_hurwitz))
        if H is None or not proves(A, 0.5 * H):
            check(A)
        transform = preconditioner(V, dim, hessian=H) if precondition else None
        # the linearization's stationary directions (start rays) and, where V's
        # Hessian is positive definite, the limit of Vdot / V at the origin along the
        # top one: a lower bound of the supremum on every sublevel set (the chains
        # approach the origin only down to the core, and from outside)
        core, directions = None, None
        # V's local degree: a degree-1 V (the L1 form) has no Hessian there, and the
        # core is its logarithmic norm (roacert._region._homogeneous)
        degree = local_degree(V, dim, device=device)
        if degree == 1:
            core = degree_one_core(V, dim, A, device=device, discrete=discrete)
            if core is not None:
                direction = (core[1] if transform is None
                             else np.linalg.solve(transform, core[1]))
                core = (core[0] + kappa, direction, max(core[2], kappa))
            directions = (linearization_directions(A, H, transform, discrete=discrete)
                          if seeded else None)
        elif H is not None and np.all(np.isfinite(H)) and _definite_with_margin(
                0.5 * (H + H.T), 0.0):
            values, vecs = linearization_directions(A, H, transform, return_values=True,
                                                    discrete=discrete)
            core = ((float(values[0]) + kappa if kappa else float(values[0]), vecs[0],
                     max(float(np.max(np.abs(values))), kappa))
                    if np.all(np.isfinite(values)) else None)
            directions = vecs if seeded else None
        elif seeded:
            directions = linearization_directions(A, H, transform, discrete=discrete)
        return cls(A=A, H=H, transform=transform, core=core, directions=directions,
                   degree=degree)

    def geometry(self, system, V, kind, *, dtype, device, kappa=0.0, domain=None,
                 domain_mode="contain"):
        """The level-independent :class:`Region` (at level 1) of this linearization."""
        return Region(system, V, 1.0, kind=kind, transform=self.transform, dtype=dtype,
                      device=device, directions=self.directions, core=self.core,
                      kappa=kappa, domain=domain, domain_mode=domain_mode,
                      degree=self.degree)


@dataclass(frozen=True, eq=False)
class Problem:
    """A checked problem: its dimension, linearization and level-independent geometry."""

    dim: int
    linearization: Linearization
    geometry: Region


def prepare_problem(system, V, sampler, kind, kappa=0.0, domain=None,
                    domain_mode="contain"):
    """Check ``system`` and ``V`` and build the geometry every level copies.

    The geometry is a :class:`Region` (whitening, seed rays, the whitened forms
    of the structured paths): its matrices cost seconds at ``N`` in the
    thousands and do not depend on the level.

    Parameters
    ----------
    system, V : callables
    sampler : the sampler step (its ``dtype``, ``device``, ``precondition`` and
        ``linearization_starts``, where it has them)
    kind : {"sublevel", "boundary"}
    kappa : float, default=0.0
        The margin of the decrease condition (:class:`~roacert.ROACertifier`).
    domain : None, (lo, hi) or callable, default=None
        The certifier's ``domain`` parameter (:meth:`Domain.of
        <roacert._region._domain.Domain.of>`).
    domain_mode : {"contain", "intersect"}, default="contain"

    Returns
    -------
    problem : Problem
    """
    dtype, device = dtype_of(sampler), device_of(sampler)
    try:
        torch.zeros(1, dtype=dtype, device=device)
    except (RuntimeError, AssertionError, TypeError) as exc:
        raise ValueError(
            f"sampler device={device!r} cannot be used on this machine: {exc}") from None
    discrete = is_discrete(system)  # Region refuses region="boundary" for a map
    dim, A = check_problem(system, V, dtype, device)
    domain = check_domain(domain, dim, device)
    linearization = Linearization.at_origin(
        V, dim, A, device=device, precondition=getattr(sampler, "precondition", True),
        seeded=bool(getattr(sampler, "linearization_starts", 0)), discrete=discrete,
        kappa=kappa)
    return Problem(dim=dim, linearization=linearization,
                   geometry=linearization.geometry(system, V, kind, dtype=dtype,
                                                   device=device, kappa=kappa,
                                                   domain=domain,
                                                   domain_mode=domain_mode))


def check_domain(spec, dim, device):
    """The :class:`~roacert._region._domain.Domain` of ``spec``, checked to hold the origin."""
    domain = Domain.of(spec, dim)
    if domain is not None and not domain.is_box:
        zero = torch.zeros(1, dim, dtype=torch.float64, device=device)
        g0 = call_user("domain", lambda x: domain.violation(x), zero)
        if not float(g0.reshape(-1)[0]) < 0:
            raise ValueError(f"domain g(0) = {float(g0.reshape(-1)[0]):.3g}: the origin must "
                             "lie strictly inside the domain (g(0) < 0)")
    return domain
