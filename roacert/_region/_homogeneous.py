"""The core of a candidate that is locally homogeneous of degree 1: ``V ~ |C x|_1``.

A candidate of the L1 form (``NeuralLyapunov(norm="l1")``) has no Hessian at
the origin: there ``V(x) = n(x) + o(|x|)`` with the polyhedral norm
``n(x) = |C x|_1`` (``C`` of full column rank). Along a direction ``u``,
``Vdot / V`` tends to ``D n(u)[A u] / n(u)`` (``A`` the Jacobian of ``f`` at the
origin), and the supremum of that limit over the directions is the logarithmic
norm ``mu_n(A)`` of ``A`` for ``n`` (:func:`log_norm`). That plays the part the top
eigenvalue of the pencil plays for a locally quadratic ``V``: the region's
``core`` (:doc:`/certificate`, "The core and the linearization").

Here: the local degree of ``V`` (declared by ``V.homogeneity_degree``, or
estimated, :func:`estimated_degree`), the check of a declared
``V.local_norm_matrix()``, the vertices of the unit ball of ``n``, the
logarithmic norm (exact by the vertices, or bounded above by a linear program),
the induced norm of a map, and the core of a degree-1 candidate
(:func:`degree_one_core`).
"""

from __future__ import annotations

import itertools
import math

import numpy as np
import scipy.optimize
import scipy.sparse
import torch

__all__ = ["DEGREE_ATOL", "DEGREE_STEPS", "MAX_VERTEX_SUBSETS", "checked_norm_matrix",
           "core_hint", "degree_one_core", "estimated_degree", "induced_norm",
           "local_degree", "log_norm", "log_norm_upper_bound", "norm_vertices"]

# The degree is estimated from V(t u) / V(t' u) for consecutive t of DEGREE_STEPS,
# p = log(V(t u) / V(t' u)) / log(t / t'), on DEGREE_DIRECTIONS random directions; V is
# of degree d when every estimate lies within DEGREE_ATOL of d. For V = a t + b t^2
# along a ray the estimate of the first pair is 1 + log10((1 + 1e-2 b/a) / (1 + 1e-3
# b/a)): within 0.1 of 1 up to b/a = 30.
DEGREE_STEPS = (1e-2, 1e-3, 1e-4)
DEGREE_DIRECTIONS = 16
DEGREE_ATOL = 0.1
# A declared local_norm_matrix C is checked against V: |V(t u) / t - |C u|_1| at most
# NORM_CHECK_RTOL of |C u|_1 at t = NORM_CHECK_STEP on the same directions
NORM_CHECK_STEP = 1e-5
NORM_CHECK_RTOL = 1e-2
# The vertices of {|C x|_1 <= 1} are enumerated over the (n - 1)-subsets of C's rows
# up to this many subsets; beyond it the logarithmic norm is bounded by a linear program
MAX_VERTEX_SUBSETS = 20000
# a row of C is zero at a vertex below this share of |c_i| |v|
_ZERO_RTOL = 1e-10


def local_degree(V, dim, device="cpu"):
    """V's local degree of homogeneity at the origin: 1, 2 or None.

    The declared ``V.homogeneity_degree`` (1 or 2) where the candidate has one
    (trusted: a declared degree 1 is checked through its
    :func:`checked_norm_matrix`), else the estimate of :func:`estimated_degree`.

    Raises
    ------
    ValueError
        When a declared degree is not 1 or 2.
    """
    declared = getattr(V, "homogeneity_degree", None)
    if declared is None:
        return estimated_degree(V, dim, device=device)
    if isinstance(declared, bool) or declared not in (1, 2):
        raise ValueError(f"V.homogeneity_degree must be 1 or 2, got {declared!r}")
    return int(declared)


def _directions(dim, device):
    """The fixed unit directions of the degree estimate and the norm check (float64)."""
    u = np.random.RandomState(0).standard_normal((DEGREE_DIRECTIONS, dim))
    u /= np.linalg.norm(u, axis=1, keepdims=True)
    return torch.as_tensor(u, dtype=torch.float64, device=device)


def _values(V, x):
    with torch.no_grad():
        return V(x).detach().to(dtype=torch.float64).cpu().numpy().reshape(-1)


def estimated_degree(V, dim, device="cpu"):
    """The local degree of ``V`` at the origin, 1 or 2, or None.

    ``p = log(V(t u) / V(t' u)) / log(t / t')`` for consecutive ``t`` of
    :data:`DEGREE_STEPS` on :data:`DEGREE_DIRECTIONS` fixed random directions; ``V``
    is of degree ``d`` when every ``p`` lies within :data:`DEGREE_ATOL` of ``d``.

    Parameters
    ----------
    V : callable
    dim : int
    device : str or torch.device, default="cpu"

    Returns
    -------
    degree : {1, 2} or None
    """
    u = _directions(dim, device)
    v = np.stack([_values(V, t * u) for t in DEGREE_STEPS])
    if not np.all(np.isfinite(v)) or np.any(v <= 0):
        return None
    steps = np.log(np.asarray(DEGREE_STEPS))
    p = np.diff(np.log(v), axis=0) / np.diff(steps)[:, None]
    for degree in (1, 2):
        if np.all(np.abs(p - degree) <= DEGREE_ATOL):
            return degree
    return None


def checked_norm_matrix(V, dim, device="cpu"):
    """``V.local_norm_matrix()`` as a float64 array, checked against ``V``.

    Raises
    ------
    ValueError
        When ``C`` is not a finite ``(m, dim)`` matrix of full column rank, or when
        ``V(t u) / t`` differs from ``|C u|_1`` by more than :data:`NORM_CHECK_RTOL`
        at ``t =`` :data:`NORM_CHECK_STEP` on the fixed directions.
    """
    C = np.asarray(V.local_norm_matrix(), dtype=float)
    if C.ndim != 2 or C.shape[1] != dim or not np.all(np.isfinite(C)):
        raise ValueError(f"V.local_norm_matrix() must be a finite (m, {dim}) matrix, got "
                         f"shape {C.shape}")
    if np.linalg.matrix_rank(C) < dim:
        raise ValueError("V.local_norm_matrix() must have full column rank: |C x|_1 is "
                         "then a norm, and V positive definite near the origin")
    u = _directions(dim, device)
    ratio = _values(V, NORM_CHECK_STEP * u) / NORM_CHECK_STEP
    norm = np.abs(u.cpu().numpy() @ C.T).sum(axis=1)
    err = np.max(np.abs(ratio - norm) / norm)
    if not err <= NORM_CHECK_RTOL:
        raise ValueError(
            f"V.local_norm_matrix() does not describe V near the origin: V(t u) / t and "
            f"|C u|_1 differ by a relative {err:.3g} at t = {NORM_CHECK_STEP:g}")
    return C


def core_hint(degree):
    """What a candidate of local degree ``degree`` must provide for its core."""
    if degree == 1:
        return (" V is locally homogeneous of degree 1 (V(t u) / V(u) ~ t): declare "
                "V.homogeneity_degree = 1 and V.local_norm_matrix() returning C with "
                "V(x) = |C x|_1 + o(|x|) near the origin, and the core is covered by the "
                "logarithmic norm of the linearization.")
    return ""


def _subset_count(m, n):
    return math.comb(m, n - 1)


def norm_vertices(C, subsets=None):
    """The vertices of the unit ball ``{|C x|_1 <= 1}``, one of each pair ``+-v``.

    A vertex lies on ``n - 1`` linearly independent hyperplanes ``c_i x = 0``
    (``C`` of shape ``(m, n)``, full column rank): every ``(n - 1)``-subset of rows
    of rank ``n - 1`` gives one pair.

    Parameters
    ----------
    C : ndarray of shape (m, n)
    subsets : iterable of tuples or None, default=None
        The row subsets to try; None for all of them.

    Returns
    -------
    vertices : ndarray of shape (k, n)
        With ``|C v|_1 = 1``.
    zero : ndarray of shape (k, m), bool
        The rows ``c_i`` with ``c_i v = 0`` (to a relative 1e-10) at each vertex.
    """
    C = np.asarray(C, dtype=float)
    m, n = C.shape
    if subsets is None:
        subsets = itertools.combinations(range(m), n - 1)
    out, on = [], []
    for rows in subsets:
        if n == 1:
            v = np.ones(1)
        else:
            _, s, vt = np.linalg.svd(C[list(rows)])
            if s[-1] <= 1e-12 * s[0]:
                continue
            v = vt[-1]
        out.append(v)
        on.append(list(rows))
    if not out:
        return np.empty((0, n)), np.empty((0, m), dtype=bool)
    V = np.asarray(out)
    V = V / np.abs(V @ C.T).sum(axis=1, keepdims=True)
    Cv = V @ C.T
    scale = np.linalg.norm(C, axis=1)[None, :] * np.linalg.norm(V, axis=1)[:, None]
    # the subset's own rows are zero whatever their rounding (their |c_i A v| then
    # counts: never less than the signed term, so the rate errs upwards)
    zero = np.abs(Cv) <= _ZERO_RTOL * scale
    for k, rows in enumerate(on):
        zero[k, rows] = True
    return V, zero


def _vertex_rates(A, C, vertices, zero):
    """``D n(v)[A v]`` at each vertex (``n(v) = 1``): the upper Dini derivative."""
    CAv = vertices @ (C @ A).T
    sign = np.sign(vertices @ C.T)
    return np.where(zero, np.abs(CAv), sign * CAv).sum(axis=1)


def _inner_direction(A, C, v, zero, delta=1e-4):
    """A direction inside the cell next to vertex ``v`` that the flow of ``A`` enters.

    Along it (not on a hyperplane ``c_i x = 0``) ``Vdot / V`` tends to
    ``s^T C A u / s^T C u`` for the cell's signs ``s``, which approaches the
    vertex's ``D n(v)[A v]`` as ``delta`` goes to 0.
    """
    if not np.any(zero):
        w = np.zeros_like(v)
    else:
        Cz = C[zero]
        target = np.where(C[zero] @ (A @ v) >= 0, 1.0, -1.0)
        w = np.linalg.lstsq(Cz, target, rcond=None)[0]
    u = v / np.linalg.norm(v)
    if np.any(w):
        u = u + delta * w / np.linalg.norm(w)
    return u / np.linalg.norm(u)


def log_norm(A, C, return_direction=False, max_subsets=MAX_VERTEX_SUBSETS):
    """The logarithmic norm of ``A`` for the norm ``n(x) = |C x|_1``.

    ``mu_n(A) = lim_{h -> 0+} (||I + h A||_n - 1) / h``: the supremum over ``x`` of
    ``D n(x)[A x] / n(x)``, the rate at which ``n`` grows along ``dx/dt = A x``.
    ``x -> n((I + h A) x)`` is convex, so ``||I + h A||_n`` is reached at a vertex of
    the unit ball of ``n`` and ``mu_n(A)`` is the largest ``D n(v)[A v]`` over the
    vertices (:func:`norm_vertices`): exact. With more than ``max_subsets`` row
    subsets to enumerate, the value is :func:`log_norm_upper_bound` instead (an
    upper bound), and the direction the best of ``max_subsets`` random subsets.
    For a square invertible ``C``, ``mu_n(A) = mu_1(C A C^{-1})``.

    Parameters
    ----------
    A : ndarray of shape (n, n)
    C : ndarray of shape (m, n)
        Full column rank.
    return_direction : bool, default=False
        Also return a unit direction inside a cell next to the maximising vertex
        (along it the limit of ``Vdot / V`` is within ``1e-4`` relative of the
        value) and the largest ``|D n(v)[A v]|`` over the vertices.
    max_subsets : int, default=MAX_VERTEX_SUBSETS

    Returns
    -------
    mu : float
    direction : ndarray of shape (n,)
        Only with ``return_direction``.
    scale : float
        Only with ``return_direction``.
    """
    A, C = np.asarray(A, dtype=float), np.asarray(C, dtype=float)
    vertices, zero, exact = _vertices_of(C, max_subsets)
    rates = _vertex_rates(A, C, vertices, zero)
    k = int(np.argmax(rates))
    mu = float(rates[k]) if exact else log_norm_upper_bound(A, C)
    if not return_direction:
        return mu
    scale = max(float(np.max(np.abs(rates))), abs(mu))
    return mu, _inner_direction(A, C, vertices[k], zero[k]), scale


def log_norm_upper_bound(A, C):
    """An upper bound of the logarithmic norm of ``A`` for ``|C x|_1``, by a linear program.

    Any ``H`` with ``C A = H C`` carries the flow: ``C e^{tA} x = e^{tH} C x``, so
    ``|C e^{tA} x|_1 <= e^{t mu_1(H)} |C x|_1``, with ``mu_1(H) = max_j (H_jj +
    sum_{i != j} |H_ij|)`` the column measure. The smallest ``mu_1(H)`` over such
    ``H`` (a linear program) is therefore an upper bound of ``mu_n(A)``; it is exact
    for a square invertible ``C`` (``H = C A C^{-1}``, the only solution) and can
    exceed it otherwise (the condition is sufficient, not necessary: by up to 13%
    on random ``(n, m) = (4, 7)`` cases).

    Parameters
    ----------
    A : ndarray of shape (n, n)
    C : ndarray of shape (m, n)

    Returns
    -------
    bound : float
        ``inf`` when the program fails.
    """
    return _column_lp(A, C, diagonal_abs=False)


def _column_lp(A, C, diagonal_abs):
    """min over ``H C = C A`` of ``max_j sum_i T_ij`` (``T >= |H|`` off the diagonal)."""
    A, C = np.asarray(A, dtype=float), np.asarray(C, dtype=float)
    m, n = C.shape
    nh = m * m  # H_ij at index i * m + j; T_ij at nh + i * m + j; t at 2 nh
    eye = scipy.sparse.identity(m, format="csr")
    # (H C)_{ik} = sum_j H_ij C_jk: rows i * n + k
    eq = scipy.sparse.kron(eye, scipy.sparse.csr_matrix(C.T))
    A_eq = scipy.sparse.hstack([eq, scipy.sparse.csr_matrix((m * n, nh + 1))])
    b_eq = (C @ A).reshape(-1)
    off = np.ones((m, m)) - (0.0 if diagonal_abs else np.eye(m))
    idx = np.flatnonzero(off.reshape(-1))
    rows, cols, vals = [], [], []
    r = 0
    for i in idx:  # H_ij - T_ij <= 0 and -H_ij - T_ij <= 0
        rows += [r, r, r + 1, r + 1]
        cols += [i, nh + i, i, nh + i]
        vals += [1.0, -1.0, -1.0, -1.0]
        r += 2
    for j in range(m):  # column j: (diag H_jj unless diagonal_abs) + sum T_ij - t <= 0
        for i in range(m):
            rows.append(r)
            cols.append(nh + i * m + j if off[i, j] else i * m + j)
            vals.append(1.0)
        rows.append(r)
        cols.append(2 * nh)
        vals.append(-1.0)
        r += 1
    A_ub = scipy.sparse.csr_matrix((vals, (rows, cols)), shape=(r, 2 * nh + 1))
    cost = np.zeros(2 * nh + 1)
    cost[-1] = 1.0
    bounds = [(None, None)] * nh + [(0, None)] * nh + [(None, None)]
    res = scipy.optimize.linprog(cost, A_ub=A_ub, b_ub=np.zeros(r), A_eq=A_eq,
                                 b_eq=b_eq, bounds=bounds, method="highs")
    if res.status != 0:
        return math.inf
    H = res.x[:nh].reshape(m, m)
    # the program's H meets H C = C A to its tolerance; H + (C A - H C) C^+ meets it
    # to rounding (C^+ C = I for C of full column rank), and its measure is the bound
    H = H + (C @ A - H @ C) @ np.linalg.pinv(C)
    Hd = np.abs(H) * off + (0.0 if diagonal_abs else np.diag(np.diag(H)))
    return float(np.max(Hd.sum(axis=0)))


def induced_norm(A, C, return_direction=False, max_subsets=MAX_VERTEX_SUBSETS):
    """The norm of ``x -> A x`` induced by ``n(x) = |C x|_1``: ``max n(A x) / n(x)``.

    For a map with ``V ~ n`` near the origin, ``(V(F(x)) - V(x)) / V(x)`` tends
    to ``n(A u) / n(u) - 1`` along ``u``, whose supremum is this value minus 1.
    ``n(A x)`` is convex, so the maximum over the unit ball is at a vertex:
    exact by :func:`norm_vertices`; beyond ``max_subsets`` row subsets, the
    smallest ``||H||_1`` (largest column sum of ``|H|``) over ``H C = C A``, an
    upper bound by the argument of :func:`log_norm_upper_bound`, and the
    direction the best of ``max_subsets`` random subsets.

    Parameters
    ----------
    A : ndarray of shape (n, n)
        The Jacobian of the map at the origin.
    C : ndarray of shape (m, n)
        Full column rank.
    return_direction : bool, default=False
        Also return the unit maximising vertex direction (the limit is
        continuous in the direction, so it is reached there) and the largest
        ``|n(A v) - 1|`` over the vertices.
    max_subsets : int, default=MAX_VERTEX_SUBSETS

    Returns
    -------
    norm : float
    direction : ndarray of shape (n,)
        Only with ``return_direction``.
    scale : float
        Only with ``return_direction``.
    """
    A, C = np.asarray(A, dtype=float), np.asarray(C, dtype=float)
    vertices, _, exact = _vertices_of(C, max_subsets)
    values = np.abs(vertices @ (C @ A).T).sum(axis=1)
    k = int(np.argmax(values))
    norm = float(values[k]) if exact else _column_lp(A, C, diagonal_abs=True)
    if not return_direction:
        return norm
    scale = max(float(np.max(np.abs(values - 1.0))), abs(norm - 1.0))
    return norm, vertices[k] / np.linalg.norm(vertices[k]), scale


def _vertices_of(C, max_subsets):
    """``(vertices, zero, exact)``: all vertices, or those of ``max_subsets`` random subsets."""
    m, n = C.shape
    exact = _subset_count(m, n) <= max_subsets
    subsets = None
    if not exact:
        rng = np.random.RandomState(0)
        subsets = (tuple(rng.choice(m, n - 1, replace=False)) for _ in range(max_subsets))
    return (*norm_vertices(C, subsets), exact)


def degree_one_core(V, dim, A, device="cpu", discrete=False):
    """The core of a candidate of local degree 1: ``(rate, direction, scale)`` or None.

    With a declared ``V.local_norm_matrix()`` (checked by
    :func:`checked_norm_matrix`): ``mu_n(A)`` (:func:`log_norm`; for a map
    ``||A||_n - 1``, :func:`induced_norm`), a unit direction
    (original coordinates) along which the limit of ``Vdot / V`` approaches it,
    and the largest magnitude of the vertices' rates. None without it: the local
    norm ``lim V(t u) / t`` could only be estimated, and the rate is not computed
    from an estimate.

    Parameters
    ----------
    V : callable
    dim : int
    A : ndarray of shape (dim, dim)
        The Jacobian of ``f`` at the origin.
    device : str or torch.device, default="cpu"
    discrete : bool, default=False
        Whether ``A`` is the Jacobian of a map (the monitored ratio is then
        ``(V(F(x)) - V(x)) / V(x)``).

    Returns
    -------
    core : tuple (rate, direction, scale) or None
    """
    if not callable(getattr(V, "local_norm_matrix", None)):
        return None
    C = checked_norm_matrix(V, dim, device=device)
    if discrete:
        norm, direction, scale = induced_norm(A, C, return_direction=True)
        return norm - 1.0, direction, scale
    return log_norm(A, C, return_direction=True)
