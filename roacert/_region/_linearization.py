"""The linearization at the origin: Hessian of ``V``, whitening, stationary directions.

Everything here is float64 numpy, computed once per fit: the whitening matrix ``T``
of a region (:func:`preconditioner`), and the stationary directions of the
linearised decay ratio (:func:`linearization_directions`) that seed chains and
give the limit of the monitored quantity at the origin (the region's ``core``).
"""

from __future__ import annotations

import numpy as np
import scipy.linalg
import torch

from roacert._region._decrease import decrease_form

__all__ = ["SPHERE_TOL", "is_sphere_form", "linearization_directions", "preconditioner"]

# On the linear-quadratic path, whitening by the quadratic form makes V = |y|^2 up to
# the rounding of T; when T^T P T is the identity to this tolerance, the path reads
# V from |y|^2 and needs no product with it (half the flops of a step). The
# difference is at most this relative amount in the working V, and every reported
# value is re-evaluated exactly by the float64 reference.
SPHERE_TOL = 1e-9


def is_sphere_form(B):
    """Whether the form ``B`` is the identity to :data:`SPHERE_TOL` (max-abs)."""
    return bool(np.max(np.abs(B - np.eye(B.shape[0]))) <= SPHERE_TOL)


# up to this dimension the Hessian is taken by torch.autograd.functional.hessian;
# above it by batched Hessian-vector products (roacert.lyapunov.hessian_at_origin)
_DENSE_HESSIAN_MAX_DIM = 256


def _hessian_at_origin(V, dim, device="cpu"):
    """Hessian of V at the origin (numpy, float64), or None if unavailable.

    ``V`` is evaluated on ``device`` (that of a candidate whose parameters live on a GPU).
    """
    method = getattr(V, "hessian_at_origin", None)
    if callable(method):
        return np.asarray(method(), dtype=float)
    if dim > _DENSE_HESSIAN_MAX_DIM:
        # one chunked, batched Hessian-vector pass instead of dim backward passes
        from roacert.lyapunov import hessian_at_origin

        try:
            return hessian_at_origin(V, dim, device=device)
        except Exception:  # a candidate that is not twice differentiable at 0
            return None
    zero = torch.zeros(dim, dtype=torch.float64, device=device)

    def scalar(x):
        return V(x.unsqueeze(0)).reshape(())

    try:
        H = torch.autograd.functional.hessian(scalar, zero)
    except Exception:  # a candidate that is not twice differentiable at 0
        return None
    return H.detach().cpu().numpy()


def preconditioner(V, dim, hessian="compute", device="cpu"):
    """Whitening matrix ``T`` (numpy, float64) with ``x = T @ y``.

    ``T = L^{-T}`` where ``L L^T = H / 2`` and ``H`` is the Hessian of ``V`` at the
    origin, so that ``V`` is ``|y|^2`` to second order. The identity is returned
    when the Hessian is not available or not positive definite (then ``V`` is not
    locally quadratic and whitening does not apply).

    Parameters
    ----------
    V : callable
        Lyapunov candidate, ``(batch, dim) -> (batch,)``.
    dim : int
        State dimension.
    hessian : "compute", ndarray of shape (dim, dim) or None, default="compute"
        An already computed Hessian of ``V`` at the origin, ``None`` for "not
        available", or ``"compute"`` to take it by autograd.
    device : torch.device or str, default="cpu"
        Where ``V`` is evaluated for ``"compute"`` (that of a candidate whose
        parameters live on a GPU).

    Returns
    -------
    T : ndarray of shape (dim, dim)
        Upper triangular; pass it as ``Region(..., transform=T)``.
    """
    H = _hessian_at_origin(V, dim, device) if isinstance(hessian, str) else hessian
    if H is None or not np.all(np.isfinite(H)):
        return np.eye(dim)
    P = 0.5 * (H + H.T) / 2.0
    try:
        L = np.linalg.cholesky(P)
    except np.linalg.LinAlgError:
        return np.eye(dim)
    # L^{-T} by triangular inversion (a third of the flops of a general inverse)
    inv, info = scipy.linalg.lapack.dtrtri(L, lower=1)
    if info != 0:
        return np.eye(dim)
    return np.ascontiguousarray(np.tril(inv).T)


def linearization_directions(A, H=None, transform=None, return_values=False,
                             discrete=False):
    """Stationary directions of the linearised decay ratio, in whitened coordinates.

    Near the origin ``Vdot / V`` is the ratio of quadratic forms
    ``x^T (A^T P + P A) x / x^T P x`` with ``A`` the Jacobian of ``f`` and
    ``P = H / 2`` half the Hessian of ``V`` at the origin; its stationary directions
    are the generalized eigenvectors of that pencil. For a linear system with a
    quadratic candidate they are the exact maximisers at every level; for a
    nonlinear system they are the directions along which the linearisation decays
    slowest or fastest, and a natural set of places to start looking.

    Parameters
    ----------
    A : ndarray of shape (dim, dim)
        Jacobian of the vector field at the origin.
    H : ndarray of shape (dim, dim) or None, default=None
        Hessian of ``V`` at the origin; ``None`` uses the identity.
    transform : ndarray of shape (dim, dim) or None, default=None
        Whitening matrix ``T`` (``x = T y``) of the region.
    return_values : bool, default=False
        Also return the eigenvalues: the values of the linearised ratio along the
        directions. With ``H`` the true Hessian (positive definite), the largest
        is the limit of ``Vdot / V`` at the origin along its direction, so the
        supremum of ``Vdot / V`` over any ``{0 < V <= rho}`` is at least that.
    discrete : bool, default=False
        ``A`` is the Jacobian of a map ``F``: the ratio is the decrease ratio
        ``(V(F(x)) - V(x)) / V(x)``, whose limit along ``x`` at the origin is
        ``x^T (A^T P A - P) x / x^T P x``, and the pencil is ``(A^T P A - P, P)``.

    Returns
    -------
    values : ndarray of shape (dim,)
        Only with ``return_values``: the eigenvalues, decreasing.
    directions : ndarray of shape (dim, dim)
        Unit rows in whitened coordinates, by decreasing eigenvalue.
    """
    A = np.asarray(A, dtype=float)
    dim = A.shape[0]
    T = np.eye(dim) if transform is None else np.asarray(transform, dtype=float)
    P = np.eye(dim) if H is None else 0.5 * (np.asarray(H, dtype=float) + np.asarray(H).T) / 2
    W = T.T @ decrease_form(A, P, discrete) @ T
    B = T.T @ P @ T
    W = 0.5 * (W + W.T)
    B = 0.5 * (B + B.T)
    pencil = True
    if is_sphere_form(B):
        # whitened by P itself (the default preconditioner): the pencil is W alone
        vals, vecs = np.linalg.eigh(W)
    else:
        try:
            vals, vecs = scipy.linalg.eigh(W, B)
        except (np.linalg.LinAlgError, ValueError):
            vals, vecs = np.linalg.eigh(W)
            pencil = False  # B is not positive definite: W's values are not the ratio's
    vecs = vecs[:, ::-1].T
    vecs = vecs / np.linalg.norm(vecs, axis=1, keepdims=True)
    if not return_values:
        return vecs
    return (vals[::-1] if pencil else np.full(dim, np.nan)), vecs
