"""Fused Langevin phase for the linear-quadratic path (linear ``f``, quadratic ``V``).

On that path every quantity one Langevin step needs lies in the span of three
vectors per chain: its raw position ``u`` and the products ``Z1 = u Py`` and
``Z2 = u Wy``. When the whitening makes ``V = |y|^2`` (``region.sphere``, the
default for a quadratic candidate), ``Z1`` is ``u`` itself and a step needs the
one product ``u Wy``. The gradient of the decay ratio is ``c (Z2 - q Z1)``, the
level set's normal is ``Z1 / |Z1|``, the retraction is a radial scaling ``s``, and
the norms and inner products that the gradient clipping and the tangent-cone
projection read are inner products of ``u``, ``Z1``, ``Z2`` and the noise ``xi``.

A step's state is a stack of contiguous ``(chains, dim)`` slots, ``[u, Z2, xi]`` on a
sphere and ``[u, Z1, Z2, xi]`` otherwise. One step is:

1. one Gaussian draw, written into its slot;
2. the next raw position ``s u + a Z1 + b Z2 + sigma xi`` with per-chain scalars,
   as one batched ``(1 x slots) x (slots x dim)`` product per chain (one pass);
3. the product with ``Wy`` (and ``Py`` off a sphere) into its slot;
4. one batched product of ``(Z1, Z2)`` with the slots for the scalars of the new
   point and the normal part ``xi . Z1`` of its noise.

The retracted state ``s u`` is never formed: the sampler records ``u`` and ``s`` and
scales the best states once at the end of the phase.

The general loop of :meth:`LangevinSampler._langevin_phase` and
:func:`linear_quadratic_langevin` implement the same update rule; the tests
compare their trajectories on the same noise.
"""

from __future__ import annotations

import math

import torch

from roacert._region import ON_BOUNDARY
from roacert._region._evaluation import check_finite

__all__ = ["linear_quadratic_langevin"]


def _scalars(region, S, slots, with_noise):
    """Per-chain scalars of the raw points of a step's slots ``S``.

    ``slots = (z1, z2, xi)`` are the indices of ``Z1``, ``Z2`` and the noise in ``S``
    (``u`` is slot 0, and ``Z1`` is slot 0 too on a sphere). Returns
    ``(s, q, v, a11, a12, a22, xz)``: the retraction's scale (ones where no move is
    needed), the monitored value, ``V`` at the retracted point, the Gram entries of
    the raw ``Z1`` and ``Z2``, and ``xi . Z1`` (None without ``with_noise``: the noise
    slot then holds nothing yet).
    """
    z1, z2, xi = slots
    B = S.permute(1, 0, 2)
    # (Z1, Z2) against every slot: a (2 x slots) product per chain (MKL's batched
    # square Gram is three times slower than this on a 2-core CPU)
    G = torch.bmm(B[:, z1:z2 + 1], (B if with_noise else B[:, :xi]).transpose(1, 2))
    v_u, w_u = G[:, 0, 0], G[:, 1, 0]
    a11, a12, a22 = G[:, 0, z1], G[:, 0, z2], G[:, 1, z2]
    s = region._radial_scale(v_u)
    s2 = 1.0 if s is None else s * s
    v = v_u * s2
    vdot = w_u * s2
    q = vdot / v if region.kind == "sublevel" else vdot
    if not bool(torch.isfinite(q).all() & torch.isfinite(v).all()):
        check_finite(region, S[0] if s is None else S[0] * s[:, None], q, v, vdot)
    if s is None:
        s = torch.ones_like(v_u)
    return s, q, v, a11, a12, a22, (G[:, 0, xi] if with_noise else None)


def linear_quadratic_langevin(region, y, n_steps, *, radius, step_size, temperature, dof,
                              gscale, grad_clip, record, noise):
    """Run the Langevin phase on a linear-quadratic region with the fused step.

    Parameters
    ----------
    region : Region
        With ``region.path == "linear-quadratic"``.
    y : torch.Tensor of shape (n, dim)
        Retracted start points (whitened), already recorded by the caller.
    n_steps : int
        Langevin steps; the temperature decreases linearly to zero over them.
    radius, step_size, temperature, dof, gscale, grad_clip : float
        As in :meth:`LangevinSampler._langevin_phase`.
    record : callable
        ``record(q, u, s) -> bool``, called after every step with the monitored
        values, the raw points and the retraction's scales (the retracted states
        are ``s[:, None] * u``); True stops the phase.
    noise : GaussianNoise
        One ``(n, dim)`` draw per step, in the order the general loop draws them
        (and no more), cast to the chains' dtype.

    Returns
    -------
    steps_run : int
    stopped : bool
    """
    n, dim = y.shape
    dtype, device = y.dtype, y.device
    sphere = region.sphere
    if sphere:
        mats = (region._evaluation.PW,)
        slots = (0, 1, 2)
    else:
        PW = region._evaluation.PW
        mats = (PW[:, :dim].contiguous(), PW[:, dim:].contiguous())
        slots = (1, 2, 3)
    z1, z2, ixi = slots
    tiny = torch.finfo(dtype).tiny
    sublevel = region.kind == "sublevel"
    edge = region.rho * (1.0 - ON_BOUNDARY)
    cur = torch.empty(ixi + 1, n, dim, dtype=dtype, device=device)
    nxt = torch.empty_like(cur)

    outs = (z2,) if sphere else (z1, z2)

    def products(S):
        for i, mat in zip(outs, mats, strict=True):
            torch.mm(S[0], mat, out=S[i])

    cur[0] = y
    products(cur)
    if n_steps:
        noise.draw(out=cur[ixi])
    s, q, v, a11, a12, a22, xz = _scalars(region, cur, slots, n_steps > 0)
    drift_scale = radius * step_size
    steps_run = 0
    coef = torch.empty(n, 1, ixi + 1, dtype=dtype, device=device)
    for k in range(n_steps):
        temp = temperature * (1.0 - k / max(n_steps, 1)) / dof
        sigma = radius * math.sqrt(2.0 * temp * step_size)
        rn = torch.sqrt(a11).clamp(min=tiny)
        if sublevel:
            # gradient c (Z2 - q Z1) at the retracted point s u
            c = 2.0 * s / v
            gnorm = torch.abs(c) * torch.sqrt((a22 - 2.0 * q * a12 + q * q * a11).clamp(min=0))
            g_n = c * (a12 - q * a11) / rn
            coef2, coef1 = c, -c * q
        else:
            gnorm = 2.0 * s * torch.sqrt(a22)
            g_n = 2.0 * s * a12 / rn
            coef2, coef1 = 2.0 * s, 0.0
        kk = gscale * torch.clamp(grad_clip / (gnorm * gscale).clamp(min=1e-300), max=1.0)
        dn = kk * g_n
        xn = xz / rn
        if sublevel:
            on_edge = v >= edge
            dn = torch.where(on_edge & (dn > 0), dn, torch.zeros_like(dn))
            xn = torch.where(on_edge & (xn > 0), xn, torch.zeros_like(xn))
        # u_new = s u + a Z1 + b Z2 + sigma xi
        b = drift_scale * kk * coef2
        a = drift_scale * (kk * coef1 - dn / rn) - sigma * xn / rn
        if sphere:
            torch.add(s, a, out=coef[:, 0, 0])
        else:
            coef[:, 0, 0] = s
            coef[:, 0, z1] = a
        coef[:, 0, z2] = b
        coef[:, 0, ixi] = sigma
        torch.bmm(coef, cur.permute(1, 0, 2), out=nxt[0].unsqueeze(1))
        products(nxt)
        cur, nxt = nxt, cur
        more = k + 1 < n_steps
        if more:
            noise.draw(out=cur[ixi])
        s, q, v, a11, a12, a22, xz = _scalars(region, cur, slots, more)
        steps_run += 1
        if record(q, cur[0], s):
            return steps_run, True
    return steps_run, False
