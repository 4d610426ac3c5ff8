"""Fused Langevin phase for the linear-quadratic path (linear ``f``, quadratic ``V``).

On that path every quantity one Langevin step needs lies in the span of three
vectors per chain: its raw position ``u`` and the two rows ``Z1 = u Py`` and
``Z2 = u Wy`` of one product ``Z = u [Py | Wy]``. The gradient of the decay ratio
is ``c (Z2 - q Z1)``, the level set's normal is ``Z1 / |Z1|``, the retraction is a
radial scaling ``s``, and the norms and inner products that the gradient clipping
and the tangent-cone projection read are inner products of ``u``, ``Z1``, ``Z2``
and the noise. One step is therefore:

1. one Gaussian draw, stored next to the point;
2. the next raw position ``s u + a Z1 + b Z2 + sigma xi`` with per-chain scalars
   ``a``, ``b`` (three in-place passes over the chains);
3. one ``(chains, dim) x (dim, 2 dim)`` product written next to that position;
4. one batched product of ``(Z1, Z2)`` with ``(u, Z1, Z2, xi)`` for the scalars of
   the new point and the normal part ``xi . Z1`` of its noise;
5. one pass for the retracted state ``s u`` that the sampler records.

The general loop of :meth:`LangevinSampler._sample_chunk` and
:func:`linear_quadratic_langevin` implement the same update rule; the tests
compare their trajectories on the same noise.
"""

from __future__ import annotations

import math

import torch

from roacert._region import ON_BOUNDARY

__all__ = ["linear_quadratic_langevin"]


def _scalars(region, buf, with_noise):
    """Per-chain scalars of the raw points stored in ``buf = [u | Z1 | Z2 | xi]``.

    Returns ``(s, q, v, a11, a12, a22, xz)``: the retraction's scale (ones where
    no move is needed), the monitored value, ``V`` at the retracted point, the
    Gram entries of the raw ``Z1`` and ``Z2``, and ``xi . Z1`` (None without
    ``with_noise``: the last slot then holds nothing yet).
    """
    n, width = buf.shape
    dim = width // 4
    B4 = buf.view(n, 4, dim)
    # (Z1, Z2) against (u, Z1, Z2[, xi]): a (2 x 4) product per chain (MKL's batched
    # 4 x 4 Gram is three times slower than this on a 2-core CPU)
    G = torch.bmm(B4[:, 1:3], (B4 if with_noise else B4[:, :3]).transpose(1, 2))
    v_u, w_u = G[:, 0, 0], G[:, 1, 0]
    a11, a12, a22 = G[:, 0, 1], G[:, 0, 2], G[:, 1, 2]
    s = region._radial_scale(v_u)
    s2 = 1.0 if s is None else s * s
    v = v_u * s2
    vdot = w_u * s2
    q = vdot / v if region.kind == "sublevel" else vdot
    if not bool(torch.isfinite(q).all() & torch.isfinite(v).all()):
        u = buf[:, :dim]
        region._check_finite(u if s is None else u * s[:, None], q, v, vdot)
    if s is None:
        s = torch.ones_like(v_u)
    return s, q, v, a11, a12, a22, (G[:, 0, 3] if with_noise else None)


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
        As in :meth:`LangevinSampler._sample_chunk`.
    record : callable
        ``record(q, y) -> bool``, called after every step with the monitored values
        and the retracted states; True stops the phase.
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
    PW = region._PW
    tiny = torch.finfo(dtype).tiny
    sublevel = region.kind == "sublevel"
    edge = region.rho * (1.0 - ON_BOUNDARY)
    # [u | Z1 | Z2 | xi]: the raw point, its product and the next step's noise, so
    # that one batched Gram product gives every scalar of a step
    cur = torch.empty(n, 4 * dim, dtype=dtype, device=device)
    nxt = torch.empty_like(cur)

    def draw(buf):
        buf[:, 3 * dim:].copy_(noise.draw())

    cur[:, :dim] = y
    torch.mm(cur[:, :dim], PW, out=cur[:, dim:3 * dim])
    if n_steps:
        draw(cur)
    Y = y.clone()
    s, q, v, a11, a12, a22, xz = _scalars(region, cur, n_steps > 0)
    drift_scale = radius * step_size
    steps_run = 0
    for k in range(n_steps):
        temp = temperature * (1.0 - k / max(n_steps, 1)) / dof
        sigma = radius * math.sqrt(2.0 * temp * step_size)
        Z1, Z2, xi = cur[:, dim:2 * dim], cur[:, 2 * dim:3 * dim], cur[:, 3 * dim:]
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
        b = drift_scale * kk * coef2
        a = drift_scale * (kk * coef1 - dn / rn) - sigma * xn / rn
        u_new = nxt[:, :dim]
        torch.addcmul(Y, Z2, b[:, None], out=u_new)
        u_new.addcmul_(Z1, a[:, None]).add_(xi, alpha=sigma)
        torch.mm(u_new, PW, out=nxt[:, dim:3 * dim])
        cur, nxt = nxt, cur
        more = k + 1 < n_steps
        if more:
            draw(cur)
        s, q, v, a11, a12, a22, xz = _scalars(region, cur, more)
        torch.mul(cur[:, :dim], s[:, None], out=Y)
        steps_run += 1
        if record(q, Y):
            return steps_run, True
    return steps_run, False
