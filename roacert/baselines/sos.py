"""Sum-of-squares (SOS) region-of-attraction baselines, solved with cvxpy and Clarabel.

Polynomials are plain ``{exponent tuple: coefficient}`` dicts (no sympy). Two
programs are provided:

* :func:`sos_level`: for a fixed polynomial candidate ``V``, the largest level
  ``rho`` such that ``Vdot < 0`` on ``{0 < V <= rho}``, by the single SDP of the
  "rho trick" (a generalised S-procedure with a free multiplier ``lambda``):
  maximise ``rho`` subject to ``(x^T x)^d (V - rho) + lambda(x) Vdot(x)`` being SOS.
  At a state ``x != 0`` where ``Vdot(x) = 0`` the SOS polynomial is
  ``|x|^(2d) (V(x) - rho) >= 0``, so ``V(x) >= rho``: no zero of ``Vdot`` lies in
  ``{V < rho}``; with ``Vdot < 0`` near the origin (checked on the
  linearization), ``Vdot < 0`` on the connected component of ``{V < rho}`` at the
  origin.
* :class:`SOSRegionOfAttraction`: the V--rho (V--lambda) alternation. Starting
  from the linearization quadratic, it alternates the fixed-``V`` program above
  (which yields the multiplier ``lambda``) with a search for a new ``V`` of the
  given degree under the same multiplier, normalised to level 1, that lowers
  ``V`` on states sampled in and just outside the current level set (so the set
  ``{V <= 1}`` grows), with ``V - eps |x|^2`` SOS and the linearization of
  ``Vdot`` negative definite.

cvxpy and Clarabel are the optional extra ``roacert[sos]``; they are imported
lazily, with an error naming the extra.
"""

from __future__ import annotations

import itertools
import time
from numbers import Integral, Real

import numpy as np
from sklearn.base import BaseEstimator, _fit_context
from sklearn.utils import check_random_state
from sklearn.utils._param_validation import Interval, StrOptions

from roacert.exceptions import (
    NotAnEquilibriumError,
    NotLocallyStableError,
    RoacertError,
    SystemShapeError,
)
from roacert.systems._base import _overrides_call

__all__ = [
    "vector_field_polynomial",
    "candidate_polynomial",
    "lie_derivative_polynomial",
    "sos_level",
    "SOSLevelResult",
    "SOSRegionOfAttraction",
    "SOSSolverError",
]


class SOSSolverError(RoacertError, RuntimeError):
    """The SDP solver failed or returned a status other than optimal."""


def _require_cvxpy():
    try:
        import cvxpy as cp  # noqa: F401
    except ImportError as exc:  # pragma: no cover - depends on the environment
        raise ImportError(
            "The SOS baseline needs cvxpy and Clarabel: pip install 'roacert[sos]' "
            "(or pip install cvxpy clarabel)."
        ) from exc
    return cp


# --------------------------------------------------------------------------- polynomials
def _padd(p, q, scale=1.0):
    out = dict(p)
    for e, c in q.items():
        out[e] = out.get(e, 0.0) + scale * c
    return out


def _pmul(p, q):
    out = {}
    for e1, c1 in p.items():
        for e2, c2 in q.items():
            e = tuple(a + b for a, b in zip(e1, e2, strict=True))
            out[e] = out.get(e, 0.0) + c1 * c2
    return out


def _pderiv(p, i):
    out = {}
    for e, c in p.items():
        if e[i] > 0:
            e2 = list(e)
            e2[i] -= 1
            e2 = tuple(e2)
            out[e2] = out.get(e2, 0.0) + c * e[i]
    return out


def _pdeg(p):
    return max((sum(e) for e, c in p.items() if c != 0), default=0)


def _pclean(p, tol=0.0):
    return {e: c for e, c in p.items() if abs(c) > tol}


def _unit(dim, i, k=1):
    e = [0] * dim
    e[i] = k
    return tuple(e)


def _monomials(dim, lo, hi):
    """Exponent tuples of total degree ``lo..hi``, graded."""
    out = []
    for k in range(lo, hi + 1):
        for combo in itertools.combinations_with_replacement(range(dim), k):
            e = [0] * dim
            for v in combo:
                e[v] += 1
            out.append(tuple(e))
    return out


def _peval(p, X, chunk=200_000):
    """Evaluate a polynomial dict at the rows of ``X`` (numpy)."""
    X = np.asarray(X, dtype=np.float64)
    if not p:
        return np.zeros(X.shape[0])
    E = np.array(list(p.keys()), dtype=np.int64)
    c = np.array(list(p.values()), dtype=np.float64)
    out = np.empty(X.shape[0])
    for s in range(0, X.shape[0], chunk):
        xb = X[s : s + chunk]
        mono = np.ones((xb.shape[0], E.shape[0]))
        for j in range(X.shape[1]):
            ej = E[:, j]
            if ej.any():
                pw = [np.ones(xb.shape[0]), xb[:, j]]
                for _ in range(2, int(ej.max()) + 1):
                    pw.append(pw[-1] * xb[:, j])
                mono *= np.stack(pw, axis=1)[:, ej]
        out[s : s + chunk] = mono @ c
    return out


def _square_norm(dim, power):
    r2 = {_unit(dim, i, 2): 1.0 for i in range(dim)}
    out = {(0,) * dim: 1.0}
    for _ in range(power):
        out = _pmul(out, r2)
    return out


def _check_not_overridden(obj, classes, what):
    """Refuse a subclass of a known class whose ``__call__`` is its own.

    Its stored parameters then need not describe what it computes, so the closed
    polynomial form of the parent would be about another function.
    """
    for cls in classes:
        if isinstance(obj, cls) and _overrides_call(obj, cls):
            raise SystemShapeError(
                f"{type(obj).__name__} overrides {cls.__name__}.__call__, so its "
                f"parameters need not describe {what}.")


def vector_field_polynomial(system):
    """Polynomial form of a system's vector field, one coefficient dict per component.

    Parameters
    ----------
    system : VanDerPol, LinearSystem, SeparableCubic or list of dict
        A list of ``dim`` dicts ``{exponent tuple: coefficient}`` is returned
        unchanged (after a shape check), so any polynomial system can be given
        directly.

    Returns
    -------
    f : list of dict
        ``f[i]`` maps exponent tuples of length ``dim`` to coefficients.

    Raises
    ------
    SystemShapeError
        If the system is of another kind (SOS needs a polynomial vector field),
        including a subclass of a known system that overrides ``__call__`` (its
        stored parameters need not describe what it computes).
    NotAnEquilibriumError
        If a component has a non-zero constant term: the origin is then no
        equilibrium, and no level of any candidate can be certified.
    """
    from roacert.systems import LinearSystem, SeparableCubic, VanDerPol

    if isinstance(system, (list, tuple)):
        f = [dict(c) for c in system]
        dim = len(f)
        for i, comp in enumerate(f):
            for e in comp:
                if len(e) != dim:
                    raise SystemShapeError(
                        f"exponent {e!r} has length {len(e)}, expected dim = {dim}."
                    )
            c0 = float(comp.get((0,) * dim, 0.0))
            if c0 != 0.0:
                raise NotAnEquilibriumError(
                    f"component {i} of f has the constant term {c0:.6g}: f(0) != 0, so "
                    "the origin is not an equilibrium. Shift the state to the equilibrium.")
        return f
    _check_not_overridden(system, (VanDerPol, LinearSystem, SeparableCubic),
                          "its vector field; pass the field as a list of {exponent tuple: "
                          "coefficient} dicts, one per component")
    if isinstance(system, VanDerPol):
        mu = system.mu
        return [{(0, 1): -1.0}, {(1, 0): 1.0, (0, 1): -mu, (2, 1): mu}]
    if isinstance(system, LinearSystem):
        M, n = system.M, system.dim
        return [{_unit(n, j): float(M[i, j]) for j in range(n) if M[i, j] != 0} for i in
                range(n)]
    if isinstance(system, SeparableCubic):
        # f(x) = U (-a y + b y^3), y = U^T x.
        U, a, b, n = system.U, system.a, system.b, system.dim
        y = [{_unit(n, j): float(U[j, k]) for j in range(n) if U[j, k] != 0} for k in
             range(n)]
        g = []
        for k in range(n):
            y3 = _pmul(_pmul(y[k], y[k]), y[k])
            g.append(_padd({e: -a[k] * c for e, c in y[k].items()}, y3, scale=b[k]))
        f = []
        for i in range(n):
            comp = {}
            for k in range(n):
                comp = _padd(comp, g[k], scale=float(U[i, k]))
            f.append(_pclean(comp))
        return f
    raise SystemShapeError(
        f"No polynomial form known for {type(system).__name__}; pass the vector field as "
        "a list of {exponent tuple: coefficient} dicts, one per component."
    )


def candidate_polynomial(V, dim=None):
    """Polynomial form of a candidate as an ``{exponent tuple: coefficient}`` dict.

    Parameters
    ----------
    V : QuadraticLyapunov, PolynomialLyapunov, DictGramLyapunov or dict
    dim : int, default=None
        Needed only for a dict with string keys (``"i,j"`` format).

    Returns
    -------
    v : dict
    """
    from roacert.lyapunov import DictGramLyapunov, PolynomialLyapunov, QuadraticLyapunov

    _check_not_overridden(V, (QuadraticLyapunov, PolynomialLyapunov, DictGramLyapunov),
                          "its values; pass V as an {exponent tuple: coefficient} dict")
    if isinstance(V, dict):
        out = {}
        for e, c in V.items():
            key = tuple(int(s) for s in e.split(",")) if isinstance(e, str) else tuple(e)
            out[key] = out.get(key, 0.0) + float(c)
        return out
    if isinstance(V, QuadraticLyapunov):
        P, n = V.P, V.dim
        out = {}
        for i in range(n):
            for j in range(n):
                e = tuple(int(k) for k in np.add(_unit(n, i), _unit(n, j)))
                out[e] = out.get(e, 0.0) + float(P[i, j])
        return out
    if isinstance(V, PolynomialLyapunov):
        out = {}
        for e, c in zip(V.exponents, V.coefficients, strict=True):
            key = tuple(int(k) for k in e)
            out[key] = out.get(key, 0.0) + float(c)
        return out
    if isinstance(V, DictGramLyapunov):
        E, Q = V.exponents_, V.Q_
        out = {}
        for i in range(len(E)):
            for j in range(len(E)):
                key = tuple(int(k) for k in E[i] + E[j])
                out[key] = out.get(key, 0.0) + float(Q[i, j])
        return out
    raise SystemShapeError(f"No polynomial form known for {type(V).__name__}.")


def lie_derivative_polynomial(v, f):
    """``Vdot = sum_i dV/dx_i f_i`` of polynomial dicts.

    Parameters
    ----------
    v : dict
    f : list of dict

    Returns
    -------
    vdot : dict
    """
    out = {}
    for i, fi in enumerate(f):
        dv = _pderiv(v, i)
        if dv:
            out = _padd(out, _pmul(dv, fi))
    return _pclean(out)


def _jacobian_at_origin(f):
    n = len(f)
    A = np.zeros((n, n))
    for i, fi in enumerate(f):
        for j in range(n):
            A[i, j] = fi.get(_unit(n, j), 0.0)
    return A


def _quadratic_block(v, n):
    """Symmetric ``P`` with ``x^T P x`` the degree-2 part of ``v``."""
    P = np.zeros((n, n))
    for e, c in v.items():
        if sum(e) != 2:
            continue
        nz = [i for i, k in enumerate(e) if k]
        if len(nz) == 1:
            P[nz[0], nz[0]] += c
        else:
            P[nz[0], nz[1]] += 0.5 * c
            P[nz[1], nz[0]] += 0.5 * c
    return P


# --------------------------------------------------------------------------- SDP builder
class _SOSProgram:
    """Affine polynomial identities with SOS (Gram) constraints over one variable vector.

    An affine polynomial is ``{exponent: {var: coef}}`` with ``var = -1`` the
    constant part.
    """

    def __init__(self, dim):
        self.dim = dim
        self.n_vars = 0
        self.sos = []
        self.gram_sizes = []

    def new_vars(self, n):
        idx = np.arange(self.n_vars, self.n_vars + n)
        self.n_vars += n
        return idx

    @staticmethod
    def add(aff, poly, var=-1, scale=1.0):
        for e, c in poly.items():
            row = aff.setdefault(e, {})
            row[var] = row.get(var, 0.0) + scale * c
        return aff

    def add_sos(self, aff):
        self.sos.append(aff)

    def _gram_constraint(self, cp, y, aff):
        import scipy.sparse as sp

        degs = [sum(e) for e, row in aff.items() if any(c != 0 for c in row.values())]
        if not degs:
            return [], None
        hi, lo = max(degs), min(degs)
        basis = _monomials(self.dim, lo // 2, (hi + 1) // 2)
        if lo // 2 == 0:
            basis = [e for e in basis]
        m = len(basis)
        exps = {e: k for k, e in enumerate(aff)}
        gi, gj = [], []
        for a in range(m):
            for b in range(a, m):
                e = tuple(p + q for p, q in zip(basis[a], basis[b], strict=True))
                k = exps.setdefault(e, len(exps))
                gi.append(k)
                gj.append(a * m + b)
                if a != b:
                    gi.append(k)
                    gj.append(b * m + a)
        n_e = len(exps)
        G = sp.csr_matrix((np.ones(len(gi)), (gi, gj)), shape=(n_e, m * m))
        c0 = np.zeros(n_e)
        bi, bj, bv = [], [], []
        for e, row in aff.items():
            k = exps[e]
            for var, c in row.items():
                if var < 0:
                    c0[k] += c
                else:
                    bi.append(k)
                    bj.append(var)
                    bv.append(c)
        B = sp.csr_matrix((bv, (bi, bj)), shape=(n_e, max(self.n_vars, 1)))
        Q = cp.Variable((m, m), PSD=True)
        rhs = c0 + (B @ y if self.n_vars else 0.0)
        self.gram_sizes.append(m)
        return [G @ cp.vec(Q, order="C") == rhs], Q

    def solve(self, objective_vec, extra=None, maximize=True, solver="CLARABEL",
              solver_options=None):
        cp = _require_cvxpy()
        y = cp.Variable(self.n_vars)
        cons = []
        for aff in self.sos:
            c, _ = self._gram_constraint(cp, y, aff)
            cons += c
        if extra is not None:
            cons += extra(y)
        obj = objective_vec @ y
        prob = cp.Problem(cp.Maximize(obj) if maximize else cp.Minimize(obj), cons)
        t0 = time.perf_counter()
        try:
            prob.solve(solver=solver, **(solver_options or {}))
        except cp.error.SolverError as exc:
            raise SOSSolverError(f"{solver} failed: {exc}") from exc
        wall = time.perf_counter() - t0
        if prob.status not in ("optimal", "optimal_inaccurate"):
            raise SOSSolverError(f"{solver} returned status {prob.status!r}.")
        return np.asarray(y.value, dtype=np.float64), prob.status, wall


# --------------------------------------------------------------------------- fixed V
class SOSLevelResult:
    """Outcome of :func:`sos_level`.

    Attributes
    ----------
    rho : float
        Largest level certified by the SOS program (``rho_max`` if it binds).
    multiplier : dict
        The multiplier ``lambda`` as a polynomial dict.
    status : str
        Solver status (``"optimal"`` or ``"optimal_inaccurate"``).
    solve_time : float
        Seconds in the solver (``prob.solve``), excluding the set-up.
    total_time : float
        Seconds of the whole call, set-up included.
    gram_size : int
        Size of the Gram matrix of the SOS constraint.
    d : int
        Power of ``x^T x`` multiplying ``V - rho``.
    """

    def __init__(self, rho, multiplier, status, solve_time, total_time, gram_size, d):
        self.rho = rho
        self.multiplier = multiplier
        self.status = status
        self.solve_time = solve_time
        self.total_time = total_time
        self.gram_size = gram_size
        self.d = d

    def __repr__(self):
        return (f"SOSLevelResult(rho={self.rho:.6g}, status={self.status!r}, "
                f"solve_time={self.solve_time:.3g}, gram_size={self.gram_size})")


def _check_local_decrease(v, f):
    n = len(f)
    A = _jacobian_at_origin(f)
    P = _quadratic_block(v, n)
    if np.linalg.eigvalsh(P)[0] <= 0:
        raise NotLocallyStableError(
            "The quadratic part of V is not positive definite, so V is not a Lyapunov "
            "candidate at the origin."
        )
    W = A.T @ P + P @ A
    if np.linalg.eigvalsh(W)[-1] >= 0:
        raise NotLocallyStableError(
            "The linearization of Vdot is not negative definite: the SOS level program "
            "needs Vdot < 0 near the origin."
        )


def _lambda_degree_and_d(deg_v, deg_vdot, lambda_degree):
    d = max(1, int(np.ceil((lambda_degree + deg_vdot - deg_v) / 2)))
    return d


def sos_level(system, V, *, lambda_degree=2, rho_max=None, solver="CLARABEL",
              solver_options=None, dim=None):
    """Largest level of a fixed polynomial candidate certified by SOS (the rho trick).

    Solves the single SDP: maximise ``rho`` (``<= rho_max`` if given) subject to
    ``(x^T x)^d (V - rho) + lambda(x) Vdot(x)`` SOS, with ``lambda`` a free
    polynomial of degree ``lambda_degree`` and ``d`` the smallest integer that
    makes the first term's degree reach the second's.

    Parameters
    ----------
    system : VanDerPol, LinearSystem, SeparableCubic or list of dict
        See :func:`vector_field_polynomial`.
    V : QuadraticLyapunov, PolynomialLyapunov, DictGramLyapunov or dict
        See :func:`candidate_polynomial`.
    lambda_degree : int, default=2
        Degree of the multiplier (even).
    rho_max : float, default=None
        Cap on ``rho``. Needed when every level is certified (a linear system
        with a strict Lyapunov function), else the program is unbounded.
    solver : str, default="CLARABEL"
        cvxpy solver name.
    solver_options : dict, default=None
        Passed to ``cvxpy.Problem.solve``.
    dim : int, default=None
        Dimension, for a dict ``V`` with string keys.

    Returns
    -------
    result : SOSLevelResult

    Raises
    ------
    NotLocallyStableError
        If ``V`` or ``-Vdot`` is not locally positive definite at the origin.
    SOSSolverError
        If the solver fails or reports infeasible or unbounded.

    Notes
    -----
    The certificate is as exact as the SDP solution: an interior-point solver
    satisfies the Gram identity and the PSD constraint to its tolerance (about
    ``1e-8``), so the returned ``rho`` can exceed the true supremum by a
    correspondingly tiny amount.
    """
    if isinstance(lambda_degree, bool) or not isinstance(lambda_degree, Integral) \
            or lambda_degree < 0 or lambda_degree % 2:
        raise ValueError(f"lambda_degree must be an even integer >= 0, got {lambda_degree!r}")
    t_all = time.perf_counter()
    f = vector_field_polynomial(system)
    n = len(f)
    v = candidate_polynomial(V, dim=n if dim is None else dim)
    if any(len(e) != n for e in v):
        raise SystemShapeError(f"V has exponents of the wrong length for dim = {n}.")
    _check_local_decrease(v, f)
    vdot = lie_derivative_polynomial(v, f)
    d = _lambda_degree_and_d(_pdeg(v), _pdeg(vdot), lambda_degree)
    prog = _SOSProgram(n)
    lam_basis = _monomials(n, 0, lambda_degree)
    lam_idx = prog.new_vars(len(lam_basis))
    rho_idx = prog.new_vars(1)[0]
    r2d = _square_norm(n, d)
    aff = prog.add({}, _pmul(r2d, v))
    prog.add(aff, r2d, var=rho_idx, scale=-1.0)
    for k, e in zip(lam_idx, lam_basis, strict=True):
        prog.add(aff, _pmul({e: 1.0}, vdot), var=k)
    prog.add_sos(aff)
    c = np.zeros(prog.n_vars)
    c[rho_idx] = 1.0

    def extra(y):
        cons = [y[rho_idx] >= 0]
        if rho_max is not None:
            cons.append(y[rho_idx] <= float(rho_max))
        return cons

    try:
        y, status, wall = prog.solve(c, extra=extra, solver=solver,
                                     solver_options=solver_options)
    except SOSSolverError as exc:
        if rho_max is None and "unbounded" in str(exc).lower():
            raise SOSSolverError(
                f"{exc}: every level may be certified (a linear system with a strict "
                "Lyapunov function, say); pass rho_max to cap the level") from exc
        raise
    lam = {e: float(y[k]) for k, e in zip(lam_idx, lam_basis, strict=True)}
    return SOSLevelResult(rho=float(y[rho_idx]), multiplier=lam, status=status,
                          solve_time=wall, total_time=time.perf_counter() - t_all,
                          gram_size=prog.gram_sizes[0], d=d)


# --------------------------------------------------------------------------- alternation
def _ray_radii(v, n, U, level, r_max=1e2):
    """First radius along each unit direction ``U`` where ``v`` reaches ``level``."""
    r = np.geomspace(1e-2, r_max, 120)
    pts = (U[:, None, :] * r[None, :, None]).reshape(-1, n)
    vals = _peval(v, pts).reshape(U.shape[0], r.size)  # (n_dirs, n_r)
    above = vals >= level
    has = above.any(axis=1)
    j = np.argmax(above, axis=1)
    lo = np.where(j > 0, r[np.maximum(j - 1, 0)], 0.0)
    hi = r[j]
    for _ in range(40):  # bisection on the brackets, all rays at once
        mid = 0.5 * (lo + hi)
        up = _peval(v, U * mid[:, None]) >= level
        hi = np.where(up, mid, hi)
        lo = np.where(up, lo, mid)
    return np.where(has, hi, r_max)


class SOSRegionOfAttraction(BaseEstimator):
    """SOS synthesis of a polynomial Lyapunov candidate by V--lambda alternation.

    Parameters
    ----------
    degree : int, default=6
        Degree of ``V`` (even, >= 2); ``V`` has all monomials of degree 2 to
        ``degree``.
    lambda_degree : int, default=2
        Degree of the multiplier of ``Vdot``.
    n_iter : int, default=12
        Alternation rounds at most (each solves two SDPs). The candidate of
        the round with the largest volume estimate is kept.
    tol : float, default=1e-3
        Stop when the volume of ``{V <= rho}`` (estimated along the sampled
        directions, ``mean r(u)^dim``) grows by less than this (relative)
        between rounds.
    patience : int, default=2
        Rounds in a row without that growth before stopping.
    eps : float, default=1e-4
        Margins: ``V - eps |x|^2`` SOS and ``A^T P + P A <= -eps I`` in the V step.
    expand : float, default=1.3
        The V step lowers ``V`` on states sampled along rays up to ``expand``
        times the current boundary radius.
    n_points : int, default=2000
        States sampled for the V step's objective.
    solver : str, default="CLARABEL"
    init : candidate or None, default=None
        Starting candidate (anything :func:`candidate_polynomial` accepts, of
        degree at most ``degree``), e.g. the result of a lower degree; None
        starts from the linearization quadratic ``A^T P + P A = -I``.
    random_state : int, RandomState instance or None, default=None
        Seeds the sampled directions.

    Attributes
    ----------
    V_ : PolynomialLyapunov
        Final candidate, scaled so that its SOS-certified level is ``rho_``
        (close to 1).
    rho_ : float
        Level of ``V_`` certified by :func:`sos_level` (the last fixed-V SDP).
    terms_ : dict
        ``V_`` as ``{"i,j,...": coefficient}`` (the
        :meth:`PolynomialLyapunov.from_terms` format).
    history_ : list of dict
        Per round: ``rho`` of the fixed-V step before normalisation, solver times.
    solve_time_ : float
        Seconds spent inside the SDP solver, summed over all SDPs.
    fit_time_ : float
        Seconds of ``fit``, set-up included.
    n_iter_ : int

    Notes
    -----
    The V step keeps the previous round's multiplier ``lambda`` and imposes
    ``(x^T x)^d (V - 1) + lambda Vdot`` SOS, ``V - eps |x|^2`` SOS and a
    negative definite linearization of ``Vdot``. The previous ``V`` (scaled to
    level 1) meets the first constraint with the previous multiplier, so each
    round's fixed-V level is usually close to or above 1, but not always: the
    previous ``V`` may miss the ``eps`` margins, and the level step re-solves its
    own multiplier (one run with ``lambda_degree=0`` gave 0.998). The
    alternation keeps the best round by its volume proxy and reports the fixed-V
    SOS level of that round's ``V`` (solved again after scaling). The V step's objective, the mean
    of ``V`` over states sampled in and just beyond ``{V_prev <= 1}``, is a
    linear surrogate of the set's
    volume (the usual heuristic of the alternation literature, e.g. Jarvis-Wloszek
    et al. 2003; Topcu, Packard and Seiler 2008).

    Examples
    --------
    >>> from roacert.systems import VanDerPol
    >>> from roacert.baselines.sos import SOSRegionOfAttraction
    >>> est = SOSRegionOfAttraction(degree=4, n_iter=2, random_state=0)
    >>> est = est.fit(VanDerPol())  # doctest: +SKIP
    """

    _parameter_constraints = {
        "degree": [Interval(Integral, 2, None, closed="left")],
        "lambda_degree": [Interval(Integral, 0, None, closed="left")],
        "n_iter": [Interval(Integral, 0, None, closed="left")],
        "tol": [Interval(Real, 0, None, closed="left")],
        "patience": [Interval(Integral, 1, None, closed="left")],
        "eps": [Interval(Real, 0, None, closed="left")],
        "expand": [Interval(Real, 1, None, closed="left")],
        "n_points": [Interval(Integral, 1, None, closed="left")],
        "solver": [StrOptions({"CLARABEL", "SCS", "MOSEK", "CVXOPT"})],
        "init": "no_validation",
        "random_state": ["random_state"],
    }

    def __init__(self, *, degree=6, lambda_degree=2, n_iter=12, tol=1e-3, patience=2,
                 eps=1e-4, expand=1.3, n_points=2000, solver="CLARABEL", init=None,
                 random_state=None):
        self.degree = degree
        self.lambda_degree = lambda_degree
        self.n_iter = n_iter
        self.tol = tol
        self.patience = patience
        self.eps = eps
        self.expand = expand
        self.n_points = n_points
        self.solver = solver
        self.init = init
        self.random_state = random_state

    def _v_step(self, f, lam, d, X, n):
        _require_cvxpy()
        basis = _monomials(n, 2, self.degree)
        prog = _SOSProgram(n)
        idx = prog.new_vars(len(basis))
        r2d = _square_norm(n, d)
        aff = prog.add({}, r2d, scale=-1.0)  # -(x^T x)^d
        for k, e in zip(idx, basis, strict=True):
            mono = {e: 1.0}
            prog.add(aff, _pmul(r2d, mono), var=k)
            prog.add(aff, _pmul(lam, lie_derivative_polynomial(mono, f)), var=k)
        prog.add_sos(aff)
        pos = {}
        for k, e in zip(idx, basis, strict=True):
            prog.add(pos, {e: 1.0}, var=k)
        prog.add(pos, {_unit(n, i, 2): 1.0 for i in range(n)}, scale=-self.eps)
        prog.add_sos(pos)
        # Objective: mean of V over the sampled states (minimised).
        Phi = np.stack([_peval({e: 1.0}, X) for e in basis], axis=1)
        obj = Phi.mean(axis=0)
        A = _jacobian_at_origin(f)
        quad = [(k, e) for k, e in zip(idx, basis, strict=True) if sum(e) == 2]

        def extra(y):
            P = 0
            for k, e in quad:
                nz = [i for i, p in enumerate(e) if p]
                E = np.zeros((n, n))
                if len(nz) == 1:
                    E[nz[0], nz[0]] = 1.0
                else:
                    E[nz[0], nz[1]] = E[nz[1], nz[0]] = 0.5
                P = P + y[k] * E
            W = A.T @ P + P @ A
            W = 0.5 * (W + W.T)
            return [-W - self.eps * np.eye(n) >> 0]

        y, _, wall = prog.solve(obj, extra=extra, maximize=False, solver=self.solver)
        v = _pclean({e: float(y[k]) for k, e in zip(idx, basis, strict=True)})
        return v, wall

    @_fit_context(prefer_skip_nested_validation=True)
    def fit(self, system):
        """Synthesise ``V`` for a polynomial system.

        Parameters
        ----------
        system : VanDerPol, SeparableCubic or list of dict
            A polynomial system with a nonlinear term. A linear system's region of
            attraction is the whole space, so the level program is unbounded:
            check a candidate for it with :func:`sos_level` and ``rho_max``.

        Returns
        -------
        self : SOSRegionOfAttraction

        Raises
        ------
        ValueError
            If the system is linear.
        """
        from roacert.lyapunov import PolynomialLyapunov, QuadraticLyapunov

        self._validate_params()
        if self.degree % 2:
            raise ValueError(f"degree must be even (a candidate of odd degree cannot be "
                             f"positive definite), got {self.degree}")

        t0 = time.perf_counter()
        f = vector_field_polynomial(system)
        n = len(f)
        if max(_pdeg(fi) for fi in f) <= 1:
            raise ValueError(
                "the system is linear: if it is stable, every level of every Lyapunov "
                "candidate is certified, so the SOS level program is unbounded and there "
                "is no region to enlarge. Use sos_level(system, V, rho_max=...) to check a "
                "candidate up to a level.")
        A = _jacobian_at_origin(f)
        from scipy.linalg import solve_continuous_lyapunov

        if np.max(np.linalg.eigvals(A).real) >= 0:
            raise NotLocallyStableError("The linearization at the origin is not Hurwitz.")
        if self.init is None:
            P = solve_continuous_lyapunov(A.T, -np.eye(n))
            v = candidate_polynomial(QuadraticLyapunov(0.5 * (P + P.T)))
        else:
            v = candidate_polynomial(self.init, dim=n)
            if _pdeg(v) > self.degree:
                raise ValueError(f"init has degree {_pdeg(v)} > degree = {self.degree}.")
        rng = check_random_state(self.random_state)
        U = rng.standard_normal((self.n_points, n))
        U /= np.linalg.norm(U, axis=1, keepdims=True)
        S = rng.uniform(size=(self.n_points, 1)) ** (1.0 / n)
        history = []
        solve_time = 0.0
        res = sos_level(f, v, lambda_degree=self.lambda_degree, solver=self.solver)
        solve_time += res.solve_time
        deg_vdot_max = self.degree + max(_pdeg(fi) for fi in f) - 1
        d = _lambda_degree_and_d(self.degree, deg_vdot_max, self.lambda_degree)
        prev_share = None
        best = None  # (volume proxy, V, its fixed-V result)
        stale = 0
        n_done = 0
        for it in range(self.n_iter):
            v = {e: c / res.rho for e, c in v.items()}
            lam = res.multiplier
            if res.d != d:  # first round: quadratic V; re-solve lambda at the V-step's d
                res = sos_level(f, v, lambda_degree=self.lambda_degree + 2 * (d - res.d),
                                solver=self.solver)
                solve_time += res.solve_time
                v = {e: c / res.rho for e, c in v.items()}
                lam = res.multiplier
            radii = _ray_radii(v, n, U, 1.0)
            X = U * radii[:, None] * self.expand * S
            v_new, wall = self._v_step(f, lam, d, X, n)
            solve_time += wall
            res = sos_level(f, v_new, lambda_degree=self.lambda_degree, solver=self.solver)
            solve_time += res.solve_time
            v = v_new
            # Star-shaped volume estimate of {V <= rho}, on fixed directions.
            share = float(np.mean(_ray_radii(v, n, U, res.rho) ** n))
            history.append(dict(iteration=it, rho=res.rho, volume_proxy=share,
                                v_step_s=wall, level_step_s=res.solve_time))
            n_done += 1
            if best is None or share > best[0]:
                best = (share, v, res)
            if prev_share is not None and share - prev_share < self.tol * prev_share:
                stale += 1
                if stale >= self.patience:
                    break
            else:
                stale = 0
            prev_share = share
        if best is not None:
            _, v, res = best
        v = _pclean({e: c / res.rho for e, c in v.items()}, tol=0.0)
        final = sos_level(f, v, lambda_degree=self.lambda_degree, solver=self.solver)
        solve_time += final.solve_time
        terms = {",".join(str(k) for k in e): c for e, c in sorted(v.items())}
        self.terms_ = terms
        self.V_ = PolynomialLyapunov.from_terms(terms, dim=n)
        self.rho_ = float(final.rho)
        self.history_ = history
        self.solve_time_ = solve_time
        self.n_iter_ = n_done
        self.fit_time_ = time.perf_counter() - t0
        return self
