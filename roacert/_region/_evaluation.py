"""How a region computes its monitored quantity: three evaluation paths.

Each path computes, on a batch of whitened points ``y``, the monitored quantity
``q`` (``Vdot / V`` or ``Vdot``), its gradient, ``V`` and the unit normal of the
level set through each point, and the fused retraction and evaluation. A
:class:`~roacert._region.Region` picks its path once, when it is built
(:func:`select_evaluation`), and passes itself to every call: a path holds only the
level-independent forms it precomputed, so a region at another level
(:meth:`~roacert._region.Region.at_level`) shares it.

:class:`AutogradEvaluation`
    Any ``f`` and ``V``: automatic differentiation of ``Vdot`` (the reference).
:class:`QuadraticEvaluation`
    ``V = x^T P x`` (``quadratic_form()``), any ``f``: one pass of ``f`` and one
    vector-Jacobian product.
:class:`LinearQuadraticEvaluation`
    ``V = x^T P x`` and ``f = M x`` (``linear_part()``): one matrix product gives
    everything.
"""

from __future__ import annotations

import numpy as np
import torch

from roacert._region._decrease import decrease, decrease_form
from roacert._region._dtype import float_tensor
from roacert._region._linearization import is_sphere_form
from roacert.exceptions import NonFiniteValueError

__all__ = ["AutogradEvaluation", "LinearQuadraticEvaluation", "QuadraticEvaluation",
           "check_finite", "select_evaluation"]


def _hook(obj, name):
    """Result of an optional structure hook (``quadratic_form``, ``linear_part``)."""
    method = getattr(obj, name, None)
    if not callable(method):
        return None
    out = method()
    return None if out is None else np.asarray(out, dtype=float)


def select_evaluation(system, V, T, structure, identity, dtype, device, discrete=False,
                      kappa=0.0):
    """The cheapest exact evaluation path for ``system`` and ``V`` whitened by ``T``.

    Parameters
    ----------
    system, V : callable
        As in :class:`~roacert._region.Region`.
    T : ndarray of shape (dim, dim)
        Whitening matrix (``x = y @ T.T``).
    structure : {"auto", "none"}
        ``"none"`` always gives :class:`AutogradEvaluation`.
    identity : bool
        Whether ``T`` is the identity (its products are then skipped).
    dtype : torch.dtype
    device : torch.device
    discrete : bool, default=False
        ``system`` is a map ``F``: the numerator is ``V(F(x)) - V(x)``.
    kappa : float, default=0.0
        Margin: the numerator gains ``kappa V``.

    Returns
    -------
    AutogradEvaluation, QuadraticEvaluation or LinearQuadraticEvaluation
    """
    dim = T.shape[0]
    P = _hook(V, "quadratic_form") if structure == "auto" else None
    if P is None or P.shape != (dim, dim):
        return AutogradEvaluation()
    # V's form (exact for a symmetric P; a user's P need not be symmetric, and
    # the gradients below read x P as half the gradient of V)
    P = 0.5 * (P + P.T)
    M = _hook(system, "linear_part")
    Py = T.T @ P @ T
    Py = 0.5 * (Py + Py.T)
    if M is not None and M.shape == (dim, dim):
        # q = (y Wy y) / (y Py y): one GEMM gives value, gradient and normal;
        # whitened (Py = I): q = (y Wy y) / |y|^2 and the GEMM is with Wy alone
        Wy = T.T @ decrease_form(M, P, discrete, kappa) @ T
        Wy = 0.5 * (Wy + Wy.T)
        sphere = is_sphere_form(Py)
        PW = float_tensor(Wy if sphere else np.hstack([Py, Wy]), dtype, device)
        return LinearQuadraticEvaluation(float_tensor(Py, dtype, device), PW, sphere)
    # y -> [x | x P] in one GEMM; grad Vdot = 2 P f + J^T (2 P x). Without
    # whitening the products with T (and with P = I) are skipped: they
    # copy their operand exactly, and on V = |x|^2 (the rotated cubic)
    # they were 5 of a step's 9 (N, N) products
    TP = None if identity else float_tensor(np.hstack([T.T, T.T @ P]), dtype, device)
    P_t = None if np.array_equal(P, np.eye(dim)) else float_tensor(P, dtype, device)
    return QuadraticEvaluation(float_tensor(Py, dtype, device), TP, P_t)


def check_finite(region, y, q, v, vdot, grad=None):
    """Raise :class:`~roacert.exceptions.NonFiniteValueError` naming the first bad state."""
    ok = torch.isfinite(q)
    if grad is not None:
        ok = ok & torch.isfinite(grad).all(dim=1)
    if not bool(torch.all(ok)):
        bad = int(torch.nonzero(~ok)[0, 0])
        xb = region.to_x(y[bad]).cpu().numpy()
        what = "gradient of " if bool(torch.isfinite(q[bad])) else ""
        if getattr(region, "discrete", False):
            raise NonFiniteValueError(
                f"The {what}V or V(F(x)) is not finite at x = "
                f"{np.array2string(xb, precision=4)} (V = {float(v[bad]):.4g}, "
                f"V(F(x)) - V(x) = {float(vdot[bad]):.4g}); check that F and V are finite "
                "on the level set and that V > 0 away from the origin.")
        raise NonFiniteValueError(
            f"The {what}V or its Lie derivative is not finite at x = "
            f"{np.array2string(xb, precision=4)} (V = {float(v[bad]):.4g}, Vdot = "
            f"{float(vdot[bad]):.4g}); check that f and V are finite on the level set and"
            " that V > 0 away from the origin."
        )


class AutogradEvaluation:
    """Automatic differentiation of the user's ``f`` and ``V`` (any candidate).

    ``Vdot`` stands for the monitored numerator of
    :func:`~roacert._region._decrease.decrease` here and below: the Lie derivative,
    or ``V(F(x)) - V(x)`` for a map, plus ``kappa V``.

    Differentiates in the original coordinates and only ``Vdot``: the ratio's
    gradient is ``(grad Vdot - q grad V) / V`` with the ``grad V`` that the Lie
    derivative already computed, and both gradients go to whitened coordinates
    in one product with ``T``. That saves the backward pass through ``V`` that
    differentiating ``Vdot / V`` as a whole costs, and the one through ``to_x``.
    """

    path = "autograd"
    #: ``V`` is not known to be a quadratic form: crossings and retractions search
    quadratic = False
    sphere = False

    def value(self, region, y):
        """``V`` at whitened points (no graph)."""
        with torch.no_grad():
            v = region.V(region.to_x(y))
        return v

    def evaluate(self, region, y, need_grad, x=None):
        """``(q, grad, v, normal)`` at whitened points (``x``: ``to_x(y)`` if known)."""
        y = y.detach()
        x = region.to_x(y) if x is None else x
        n = y.shape[0]
        xg = x.detach().requires_grad_(True)
        v, vdot, grad_v, g_vdot = decrease(region.system, region.V, xg,
                                           discrete=region.discrete, kappa=region.kappa,
                                           need_grad=need_grad)
        grad = normal = None
        sublevel = region.kind == "sublevel"
        q = vdot / v if sublevel else vdot
        if need_grad:
            g_q = (g_vdot - q[:, None] * grad_v) / v[:, None] if sublevel else g_vdot
            if region._identity:
                grad, g_y = g_q, grad_v
            else:
                G = torch.cat([g_q, grad_v]) @ region.T
                grad, g_y = G[:n], G[n:]
            normal = g_y / torch.linalg.vector_norm(g_y, dim=1, keepdim=True).clamp(
                min=torch.finfo(region.dtype).tiny)
        check_finite(region, y, q, v, vdot, grad)
        return q, grad, v, normal

    def retract_evaluate(self, region, y, need_grad):
        """Fused retraction and evaluation.

        One pass of ``V`` (no graph) finds the points that must move and scales
        them by the radial guess ``sqrt(target / V)`` (exact when ``V`` is
        homogeneous of degree 2 along rays, as near the origin; ``target / V``
        for a candidate of degree 1, :meth:`~roacert._region.Region.radial_guess`).
        The evaluation at the guesses gives ``V`` there for free: rows that meet the target to
        the retraction's tolerance are done, which saves the Newton pass that
        :meth:`~roacert._region.Region.retract` would spend to confirm them; the
        rest are retracted from their original position by ``retract`` and
        evaluated again, so the result is that of ``retract`` then ``evaluate``.
        The states of the scaled points are the scaled states of that first pass
        (``to_x`` is linear), so the evaluation needs no second product with ``T``.
        """
        with torch.no_grad():
            x = region.to_x(y)
            v0 = region.V(x)
        active, target = region._retraction_targets(v0)
        y_in = y
        if torch.any(active):
            # to_x is linear: the states of the scaled points are the scaled states
            scale = torch.where(active, region.radial_guess(
                target / v0.clamp(min=torch.finfo(region.dtype).tiny)), torch.ones_like(v0))
            y = y * scale[:, None]
            x = x * scale[:, None]
        q, grad, v, normal = self.evaluate(region, y, need_grad, x=x)
        tol = max(1e-13, 4 * torch.finfo(region.dtype).eps)
        miss = active & ~(torch.abs(v - target) / target < tol)
        if torch.any(miss):
            idx = torch.nonzero(miss)[:, 0]
            y_fix = region.retract(y_in[idx])
            out = self.evaluate(region, y_fix, need_grad)
            y = y.clone()
            y[idx] = y_fix
            q, v = q.clone(), v.clone()
            q[idx], v[idx] = out[0], out[2]
            if need_grad:
                grad, normal = grad.clone(), normal.clone()
                grad[idx], normal[idx] = out[1], out[3]
        return y, q, grad, v, normal


class _QuadraticForm:
    """``V = y^T Py y`` in whitened coordinates: exact radial crossings and retractions."""

    quadratic = True
    sphere = False

    def __init__(self, Py):
        self.Py = Py

    def value(self, region, y):
        """``V`` at whitened points (no graph)."""
        with torch.no_grad():
            if self.sphere:
                return (y * y).sum(dim=1)
            return ((y @ self.Py) * y).sum(dim=1)


class QuadraticEvaluation(_QuadraticForm):
    """Quadratic ``V``, general ``f``: one pass of ``f`` and one vector-Jacobian product.

    ``grad Vdot = 2 P f + J_f^T (2 P x)``, with ``x`` and ``x P`` from one product
    ``y [T^T | T^T P]`` (skipped without whitening, and ``x P`` is ``x`` for ``P = I``).

    Parameters
    ----------
    Py : tensor of shape (dim, dim)
        The whitened form ``T^T P T``.
    TP : tensor of shape (dim, 2 dim) or None
        ``[T^T | T^T P]``; None without whitening.
    P : tensor of shape (dim, dim) or None
        ``P``; None when it is the identity.
    """

    path = "quadratic"

    def __init__(self, Py, TP, P):
        super().__init__(Py)
        self.TP = TP
        self.P = P

    def products(self, region, y):
        """``(x, x P)`` of whitened points ``y``."""
        if self.TP is None:
            return y, (y if self.P is None else y @ self.P)
        X = y @ self.TP
        return X[:, :region.dim], X[:, region.dim:]

    def evaluate(self, region, y, need_grad, xs=None):
        """``(q, grad, v, normal)`` at whitened points (``xs``: ``(x, x P)`` of ``y``)."""
        y = y.detach()
        x, xP = self.products(region, y) if xs is None else xs
        v = (x * xP).sum(dim=1)
        with torch.enable_grad():
            xg = x.detach().requires_grad_(need_grad)
            fx = region.system(xg)
            if not isinstance(fx, torch.Tensor) or fx.shape != x.shape:
                # the reference path raises the descriptive SystemShapeError
                decrease(region.system, region.V, x, discrete=region.discrete)
            vdot, gvd = self.numerator(region, xg, fx, xP, v, need_grad)
            q = vdot / v if region.kind == "sublevel" else vdot
            grad = normal = None
            if need_grad:
                gq = (gvd - (2.0 * q)[:, None] * xP) / v[:, None] if region.kind == "sublevel" \
                    else gvd
                if region._identity:
                    grad, gv = gq, xP
                else:
                    G = torch.cat([gq, xP]) @ region.T
                    grad, gv = G[: y.shape[0]], G[y.shape[0]:]
                normal = gv / torch.linalg.vector_norm(gv, dim=1, keepdim=True).clamp(
                    min=torch.finfo(region.dtype).tiny)
        check_finite(region, y, q, v, vdot, grad)
        return q, grad, v, normal

    def numerator(self, region, xg, fx, xP, v, need_grad):
        """The monitored numerator and its gradient (None without ``need_grad``).

        Vector field: ``Vdot = 2 xP . f`` with gradient ``2 P f + J^T (2 P x)``. Map:
        ``V(F(x)) - V(x) = F P F^T - V`` with gradient ``J^T (2 P F) - 2 P x``. The
        margin adds ``kappa V`` and ``2 kappa P x``. One vector-Jacobian product
        through ``f`` (or ``F``) either way.
        """
        fd = fx.detach()
        gvd = None
        if region.discrete:
            FP = fd if self.P is None else fd @ self.P
            vdot = (fd * FP).sum(dim=1) - v
            if need_grad:
                (jtp,) = torch.autograd.grad(fx, xg, grad_outputs=2.0 * FP)
                gvd = jtp - 2.0 * xP
        else:
            vdot = 2.0 * (xP * fd).sum(dim=1)
            if need_grad:
                (jtp,) = torch.autograd.grad(fx, xg, grad_outputs=2.0 * xP)
                fP = fd if self.P is None else fd @ self.P
                gvd = 2.0 * fP + jtp
        if region.kappa:
            vdot = vdot + region.kappa * v
            if need_grad:
                gvd = gvd + (2.0 * region.kappa) * xP
        return vdot, gvd

    def retract_evaluate(self, region, y, need_grad):
        """Fused retraction and evaluation.

        ``V = x . xP`` comes with the product that evaluation needs anyway, and the
        exact radial retraction scales that product, not the points again.
        """
        x, xP = self.products(region, y)
        same = xP is x  # V = |y|^2 without whitening: one tensor
        s = region._radial_scale((x * xP).sum(dim=1))
        if s is not None:
            y = y * s[:, None]
            x = y if self.TP is None else x * s[:, None]
            xP = x if same else xP * s[:, None]
        return (y,) + self.evaluate(region, y, need_grad, xs=(x, xP))


class LinearQuadraticEvaluation(_QuadraticForm):
    """Quadratic ``V`` and linear ``f``: ``q`` is a ratio of two quadratic forms in ``y``.

    One product ``y [Py | Wy]`` (``y Wy`` alone on a sphere, ``Py = I``) gives value,
    gradient, normal and retraction together.

    Parameters
    ----------
    Py : tensor of shape (dim, dim)
        The whitened form of ``V``, ``T^T P T``.
    PW : tensor of shape (dim, dim) or (dim, 2 dim)
        ``Wy`` (the whitened form of ``Vdot``) on a sphere, else ``[Py | Wy]``.
    sphere : bool
        Whether ``Py`` is the identity to :data:`~roacert._region._linearization.SPHERE_TOL`.
    """

    path = "linear-quadratic"

    def __init__(self, Py, PW, sphere):
        super().__init__(Py)
        self.PW = PW
        self.sphere = sphere

    def products(self, region, y):
        """``(y Py, y Wy)`` (``y Py`` is ``y`` on a sphere)."""
        Z = y @ self.PW
        return (y, Z) if self.sphere else (Z[:, : region.dim], Z[:, region.dim:])

    def evaluate(self, region, y, need_grad):
        """``(q, grad, v, normal)`` at whitened points."""
        return self.from_products(region, y, *self.products(region, y), need_grad)

    def from_products(self, region, y, Z1, Z2, need_grad, scale=None, v=None):
        """``Z1 = y Py`` and ``Z2 = y Wy`` give everything.

        With ``scale`` (per row), the results are those at ``scale * y``: ``V`` and
        ``Vdot`` scale by ``scale**2``, the sublevel ratio not at all, its gradient
        by ``1 / scale`` and the normal not at all, so the products are never rescaled.
        """
        if v is None:
            v = torch.linalg.vecdot(y, Z1)
        vdot = torch.linalg.vecdot(y, Z2)
        q = vdot / v
        if scale is not None:
            s2 = scale * scale
            v, vdot = v * s2, vdot * s2
        if region.kind == "boundary":
            q = vdot
        grad = normal = None
        if need_grad:
            if region.kind == "sublevel":
                c = 2.0 / v if scale is None else 2.0 * scale / v
                grad = torch.addcmul(Z2 * c[:, None], Z1, (-q * c)[:, None])
            else:
                grad = Z2 * 2.0 if scale is None else Z2 * (2.0 * scale)[:, None]
            inv = 1.0 / torch.linalg.vector_norm(Z1, dim=1).clamp(
                min=torch.finfo(region.dtype).tiny)
            normal = Z1 * inv[:, None]
        # grad is finite wherever q and v are (it is a combination of Z1 and Z2)
        check_finite(region, y if scale is None else y * scale[:, None], q, v, vdot,
                     None if bool(torch.isfinite(q).all() & torch.isfinite(v).all())
                     else grad)
        return q, grad, v, normal

    def retract_evaluate(self, region, y, need_grad):
        """Fused retraction and evaluation: the radial scale never touches the products."""
        Z1, Z2 = self.products(region, y)
        v = torch.linalg.vecdot(y, Z1)
        s = region._radial_scale(v)
        out = self.from_products(region, y, Z1, Z2, need_grad, scale=s, v=v)
        return (y if s is None else y * s[:, None],) + out
