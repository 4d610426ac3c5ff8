"""Generalised extreme value (GEV) law and its restricted maximum likelihood fit.

Sign convention (Coles 2001; Jenkinson 1955): the shape ``xi`` enters as

    G(z) = exp{-[1 + xi (z - mu) / sigma]^(-1 / xi)},

so ``xi < 0`` is the Weibull domain with finite right endpoint ``mu - sigma / xi``
and ``xi = 0`` is the Gumbel law. :data:`scipy.stats.genextreme` uses ``c = -xi``.

The maximum likelihood fit restricts ``xi`` to ``[-1, 0]`` and is computed for a
whole batch of samples at once (bootstraps refit hundreds of samples); see
:func:`gev_fit_batch` for the algorithm.
"""

from dataclasses import dataclass

import numpy as np

__all__ = [
    "GEVFit",
    "gev_logpdf",
    "gev_cdf",
    "gev_ppf",
    "gev_rvs",
    "gev_fit",
    "gev_fit_batch",
]

# Search range of the endpoint gap z - max(x), in units of the robust scale of the
# sample. Below the lower end the profile equals the xi = -1 solution to O(gap), above
# the upper end it equals the Gumbel fit to O(1 / gap).
_GAP_RANGE_FIT = (1e-6, 1e6)
_GAP_POINTS_PER_DECADE_FIT = 3
_A_MAX = 1e15
_NEWTON_TOL = 1e-11  # on |a * dg/da| / n, the gradient in log(a) per observation
_GRADIENT_TOL = 1e-4  # on |dl_p / dlog(gap)| / n, for the `converged` flag


@dataclass(frozen=True)
class GEVFit:
    """Result of a restricted GEV maximum likelihood fit (``xi`` in ``[-1, 0]``).

    Attributes
    ----------
    shape : float
        Shape ``xi`` in the Coles sign convention (``xi < 0``: finite endpoint).
    loc : float
        Location ``mu``.
    scale : float
        Scale ``sigma > 0``.
    endpoint : float
        Right endpoint ``mu - sigma / xi``; ``inf`` for the Gumbel fit (``xi = 0``).
    loglik : float
        Maximised log-likelihood, in the units of the data.
    converged : bool
        Whether every inner solve met its gradient tolerance.
    at_boundary : {None, "xi=-1", "xi=0"}
        Which boundary of the restricted parameter set holds the maximum, if any.
    """

    shape: float
    loc: float
    scale: float
    endpoint: float
    loglik: float
    converged: bool
    at_boundary: object = None


# ---------------------------------------------------------------------------
# The law
# ---------------------------------------------------------------------------


def _reduced(x, shape, loc, scale):
    """Return ``(y, t)`` with ``y = 1 + xi (x - mu) / sigma`` and ``log t`` helper."""
    x, shape, loc, scale = np.broadcast_arrays(
        np.asarray(x, dtype=float),
        np.asarray(shape, dtype=float),
        np.asarray(loc, dtype=float),
        np.asarray(scale, dtype=float),
    )
    return x, shape, (x - loc) / scale, scale


def gev_logpdf(x, shape, loc=0.0, scale=1.0):
    """Log-density of the GEV law (Coles sign convention), vectorised.

    Parameters
    ----------
    x : array-like
        Points.
    shape, loc, scale : array-like
        ``xi``, ``mu`` and ``sigma > 0``; broadcast against ``x``.

    Returns
    -------
    logpdf : ndarray
        ``-inf`` outside the support, ``nan`` where ``scale <= 0``.
    """
    x, xi, s, scale = _reduced(x, shape, loc, scale)
    with np.errstate(all="ignore"):
        gumbel = np.abs(xi) < 1e-12
        base = 1.0 + xi * s
        logbase = np.log(np.where(base > 0, base, 1.0))
        log_t = np.where(gumbel, -s, -logbase / np.where(gumbel, 1.0, xi))
        out = -np.log(scale) + (xi + 1.0) * log_t - np.exp(log_t)
        out = np.where(gumbel | (base > 0), out, -np.inf)
        out = np.where(np.isnan(x), np.nan, out)
        out = np.where(scale > 0, out, np.nan)
    return out[()]


def gev_cdf(x, shape, loc=0.0, scale=1.0):
    """Distribution function of the GEV law (Coles sign convention), vectorised.

    Parameters
    ----------
    x : array-like
        Points.
    shape, loc, scale : array-like
        ``xi``, ``mu`` and ``sigma > 0``.

    Returns
    -------
    cdf : ndarray
    """
    x, xi, s, scale = _reduced(x, shape, loc, scale)
    with np.errstate(all="ignore"):
        gumbel = np.abs(xi) < 1e-12
        base = 1.0 + xi * s
        logbase = np.log(np.where(base > 0, base, 1.0))
        log_t = np.where(gumbel, -s, -logbase / np.where(gumbel, 1.0, xi))
        out = np.exp(-np.exp(log_t))
        outside = ~gumbel & (base <= 0)
        # Beyond the support: above the endpoint (xi < 0) or below the start (xi > 0).
        out = np.where(outside, np.where(xi < 0, 1.0, 0.0), out)
        out = np.where(np.isnan(x), np.nan, out)
        out = np.where(scale > 0, out, np.nan)
    return out[()]


def gev_ppf(q, shape, loc=0.0, scale=1.0):
    """Quantile function of the GEV law (Coles sign convention), vectorised.

    Parameters
    ----------
    q : array-like
        Probabilities in ``[0, 1]``.
    shape, loc, scale : array-like
        ``xi``, ``mu`` and ``sigma > 0``.

    Returns
    -------
    ppf : ndarray
        ``mu + sigma [(-log q)^(-xi) - 1] / xi``; ``mu - sigma log(-log q)`` at ``xi = 0``.
    """
    q, xi, loc, scale = np.broadcast_arrays(
        np.asarray(q, dtype=float),
        np.asarray(shape, dtype=float),
        np.asarray(loc, dtype=float),
        np.asarray(scale, dtype=float),
    )
    with np.errstate(all="ignore"):
        gumbel = np.abs(xi) < 1e-12
        e = -np.log(q)  # standard exponential
        safe_xi = np.where(gumbel, 1.0, xi)
        w = np.where(gumbel, -np.log(e), np.expm1(-safe_xi * np.log(e)) / safe_xi)
        out = loc + scale * w
        out = np.where((q < 0) | (q > 1) | ~(scale > 0), np.nan, out)
    return out[()]


def gev_rvs(shape, loc=0.0, scale=1.0, size=None, random_state=None):
    """Draw from the GEV law (Coles sign convention) by inversion.

    Parameters
    ----------
    shape, loc, scale : array-like
        ``xi``, ``mu`` and ``sigma > 0``.
    size : int or tuple of int, default=None
        Output shape; default is the broadcast shape of the parameters.
    random_state : None, int or numpy.random.Generator, default=None
        Source of randomness; an int seeds :func:`numpy.random.default_rng`.

    Returns
    -------
    sample : ndarray
    """
    rng = np.random.default_rng(random_state)
    if size is None:
        size = np.broadcast(np.asarray(shape), np.asarray(loc), np.asarray(scale)).shape
    # -log(U) with U uniform is a standard exponential: draw it directly (no log(0)).
    e = rng.standard_exponential(size)
    return gev_ppf(np.exp(-e), shape, loc, scale)


# ---------------------------------------------------------------------------
# Restricted maximum likelihood
# ---------------------------------------------------------------------------


def _robust_scale(x):
    """Row-wise scale for standardisation: 1.4826 MAD, falling back to the std."""
    med = np.median(x, axis=-1, keepdims=True)
    s = 1.4826 * np.median(np.abs(x - med), axis=-1)
    sd = np.std(x, axis=-1)
    return np.where(s > 0, s, sd)


def _gumbel_fit(y):
    """Batched Gumbel MLE of rows of ``y`` (standardised, spread > 0).

    The location is closed form given the scale,
    ``mu = -sigma log mean(exp(-y / sigma))``, and the scale solves
    ``f(sigma) = mean(y) - E_w[y] - sigma = 0`` with weights ``w ~ exp(-y / sigma)``;
    ``f`` is strictly decreasing (``f' = -Var_w(y) / sigma^2 - 1``), positive at 0+
    and non-positive at ``mean(y) - min(y)``, so the root is unique and is found by a
    bracketed Newton iteration.

    Returns
    -------
    mu, sigma, loglik, converged : ndarray of shape (B,)
    """
    n = y.shape[-1]
    ymin = y.min(axis=-1)
    ymean = y.mean(axis=-1)
    lo = np.zeros_like(ymean)
    hi = ymean - ymin
    sigma = np.clip(np.sqrt(6.0) / np.pi * y.std(axis=-1), 1e-3 * hi, hi)
    yc = y - ymin[:, None]  # >= 0
    converged = np.zeros(y.shape[0], dtype=bool)
    for _ in range(100):
        w = np.exp(-yc / sigma[:, None])
        s0 = w.sum(axis=-1)
        e1 = (w * yc).sum(axis=-1) / s0
        e2 = (w * yc * yc).sum(axis=-1) / s0
        var = np.maximum(e2 - e1 * e1, 0.0)
        f = (ymean - ymin) - e1 - sigma
        fp = -var / sigma**2 - 1.0
        converged = np.abs(f) <= 1e-12 * np.maximum(hi, 1e-300)
        if converged.all():
            break
        lo = np.where(f > 0, sigma, lo)
        hi = np.where(f > 0, hi, sigma)
        step = sigma - f / fp
        bad = ~((step > lo) & (step < hi))
        sigma = np.where(converged, sigma, np.where(bad, 0.5 * (lo + hi), step))
    w = np.exp(-yc / sigma[:, None])
    mu = ymin - sigma * np.log(w.mean(axis=-1))
    loglik = -n * np.log(sigma) - (y - mu[:, None]).sum(axis=-1) / sigma - n
    return mu, sigma, loglik, converged


def _log_ratios(y, gaps):
    """``l = log(d / d_max)`` for ``d = gap - y`` (``y <= 0``), shape (B, Z, n)."""
    ymin = y.min(axis=-1)
    dmax = gaps - ymin[:, None]  # (B, Z)
    d = gaps[..., None] - y[:, None, :]  # (B, Z, n), sums of non-negatives: exact
    ratio = (ymin[:, None, None] - y[:, None, :]) / dmax[..., None]  # in (-1, 0]
    with np.errstate(divide="ignore"):
        l_small = np.log1p(ratio)
        l_big = np.log(d / dmax[..., None])
    return np.where(ratio > -0.5, l_small, l_big), dmax


def _a_newton(lr, a_init):
    """Maximise ``g(a) = n log a - n log mean(exp(a l)) + (a - 1) sum(l)`` for ``a >= 1``.

    ``g`` is strictly concave (``g'' = -n / a^2 - n Var_w(l)``, weights
    ``w ~ exp(a l)``), so the maximiser is ``a = 1`` when ``g'(1) <= 0`` and otherwise
    the unique root of ``g'``, found by Newton's method safeguarded by a bracket
    (geometric bisection when a step leaves it) and stopped on the size of
    ``a g'(a) / n``.

    Parameters
    ----------
    lr : ndarray of shape (..., n)
        Log-ratios ``log(d_i / d_max) <= 0``.
    a_init : ndarray of shape (...)
        Starting points (``>= 1``).

    Returns
    -------
    a, log_s0, converged : ndarrays of shape (...)
        The maximiser, ``log mean(exp(a l))`` there, and the convergence flag.
    """
    n = lr.shape[-1]
    suml = lr.sum(axis=-1)

    def derivs(a):
        e = np.exp(a[..., None] * lr)
        s0 = e.mean(axis=-1)
        m1 = (e * lr).mean(axis=-1) / s0
        m2 = (e * lr * lr).mean(axis=-1) / s0
        gp = n / a - n * m1 + suml
        gpp = -n / a**2 - n * np.maximum(m2 - m1 * m1, 0.0)
        return gp, gpp, s0

    one = np.ones_like(a_init)
    gp1, _, _ = derivs(one)
    at_one = ~(gp1 > 0)  # NaN-safe: NaN rows stay at a = 1 and are flagged later
    lo = one.copy()
    hi = np.full_like(a_init, np.inf)
    a = np.where(at_one, 1.0, np.clip(a_init, 1.0, _A_MAX))
    converged = at_one.copy()
    s0 = np.ones_like(a)
    for _ in range(200):
        gp, gpp, s0 = derivs(a)
        done = at_one | (np.abs(a * gp) <= _NEWTON_TOL * n) | (hi <= lo * (1 + 1e-15))
        converged = done
        if done.all():
            break
        lo = np.where(gp > 0, a, lo)
        hi = np.where(gp > 0, hi, a)
        with np.errstate(all="ignore"):
            step = a - gp / gpp
        step = np.clip(step, a / 10.0, a * 10.0)
        inside = (step > lo) & (step < hi)
        mid = np.where(np.isfinite(hi), np.sqrt(lo * hi), 10.0 * a)
        a_new = np.where(inside, step, mid)
        a = np.where(done, a, np.minimum(a_new, _A_MAX))
    a = np.where(at_one, 1.0, a)
    if at_one.any():
        s0 = np.where(at_one, np.exp(lr).mean(axis=-1), s0)
    return a, np.log(s0), converged


def _profile(y, gaps, a_init):
    """Profile log-likelihood over (sigma, xi in [-1, 0)) at endpoints ``z = gap``.

    For ``xi < 0`` put ``a = -1/xi``, ``d_i = z - y_i`` and ``tau = sigma / (-xi)``:
    the GEV log-likelihood is the Weibull log-likelihood of ``d`` (shape ``a``, scale
    ``tau``); ``tau^a = mean(d^a)`` maximises it, leaving

        g(z, a) = n log a - n log mean(d^a) + (a - 1) sum(log d) - n,

    computed with ``mean(d^a) = d_max^a mean((d / d_max)^a)``.

    Parameters
    ----------
    y : ndarray of shape (B, n)
        Standardised rows (maximum 0).
    gaps : ndarray of shape (B, Z)
        Gaps ``z - max(y) > 0``.
    a_init : ndarray of shape (B, Z)

    Returns
    -------
    loglik, a, tau, converged : ndarrays of shape (B, Z)
    """
    n = y.shape[-1]
    lr, dmax = _log_ratios(y, gaps)
    a, log_s0, conv = _a_newton(lr, a_init)
    log_dmax = np.log(dmax)
    loglik = n * np.log(a) - n * log_dmax - n * log_s0 + (a - 1.0) * lr.sum(axis=-1) - n
    tau = np.exp(log_dmax + log_s0 / a)
    loglik = np.where(np.isfinite(loglik), loglik, -np.inf)
    return loglik, a, tau, conv


def _a_guess(gaps, mu_g, sigma_g):
    """Starting ``a`` from the Gumbel fit: ``tau = z - mu = a sigma``."""
    return np.clip((gaps - mu_g[:, None]) / sigma_g[:, None], 1.0, _A_MAX)


def _profile_gradient(y, gap, a):
    """``d l_p / d log(gap)`` by the envelope theorem, shape (B,)."""
    n = y.shape[-1]
    lr, dmax = _log_ratios(y, gap[:, None])
    lr = lr[:, 0, :]
    dmax = dmax[:, 0]
    ea = np.exp(a[:, None] * lr)
    eam1 = np.exp((a[:, None] - 1.0) * lr)
    with np.errstate(over="ignore"):
        inv = np.exp(-lr).sum(axis=-1)
        dg = (-n * a * eam1.mean(axis=-1) / ea.mean(axis=-1) + (a - 1.0) * inv) / dmax
    return gap * dg


def _standardise(x):
    x = np.asarray(x, dtype=float)
    m = x.max(axis=-1)
    s = _robust_scale(x)
    ok = np.isfinite(x).all(axis=-1) & (s > 0) & np.isfinite(s)
    s_safe = np.where(ok, s, 1.0)
    m_safe = np.where(ok, m, 0.0)
    y = (np.where(ok[:, None], x, 0.0) - m_safe[:, None]) / s_safe[:, None]
    # Keep degenerate rows computable: give them a harmless non-constant pattern.
    if not ok.all():
        y[~ok] = -np.linspace(0.0, 1.0, x.shape[-1])
    return y, m_safe, s_safe, ok


def _fit_standardised(y):
    """Restricted MLE of standardised rows; everything in standardised units."""
    B, n = y.shape
    mu_g, sigma_g, ll_g, conv_g = _gumbel_fit(y)
    # xi = -1: z = max y = 0, sigma = tau = mean(z - y).
    tau_m1 = -y.mean(axis=-1)
    ll_m1 = -n * np.log(tau_m1) - n

    lo, hi = np.log10(_GAP_RANGE_FIT[0]), np.log10(_GAP_RANGE_FIT[1])
    n_grid = int(round((hi - lo) * _GAP_POINTS_PER_DECADE_FIT)) + 1
    u_grid = np.linspace(lo, hi, n_grid) * np.log(10.0)
    gaps = np.broadcast_to(np.exp(u_grid), (B, n_grid)).copy()
    ll_grid, a_grid, _, _ = _profile(y, gaps, _a_guess(gaps, mu_g, sigma_g))
    j = np.argmax(ll_grid, axis=-1)
    jc = np.clip(j, 1, n_grid - 2)
    rows = np.arange(B)
    ua, ub = u_grid[jc - 1], u_grid[jc + 1]
    # Golden-section search on u = log(gap), warm-starting a from the nearest point.
    r = (np.sqrt(5.0) - 1.0) / 2.0
    u1, u2 = ub - r * (ub - ua), ua + r * (ub - ua)
    a_ws = a_grid[rows, jc][:, None]
    f1, a1, _, _ = _profile(y, np.exp(u1)[:, None], a_ws)
    f2, a2, _, _ = _profile(y, np.exp(u2)[:, None], a_ws)
    f1, f2, a1, a2 = f1[:, 0], f2[:, 0], a1[:, 0], a2[:, 0]
    for _ in range(45):
        left = f1 >= f2  # the maximum lies in [ua, u2]; otherwise in [u1, ub]
        ua, ub = np.where(left, ua, u1), np.where(left, u2, ub)
        u_new = np.where(left, ub - r * (ub - ua), ua + r * (ub - ua))
        a_start = np.where(left, a1, a2)
        f_new, a_new, _, _ = _profile(y, np.exp(u_new)[:, None], a_start[:, None])
        f_new, a_new = f_new[:, 0], a_new[:, 0]
        # left: (u1, u2) <- (u_new, u1); right: (u1, u2) <- (u2, u_new)
        u1, u2 = np.where(left, u_new, u2), np.where(left, u1, u_new)
        f1, f2 = np.where(left, f_new, f2), np.where(left, f1, f_new)
        a1, a2 = np.where(left, a_new, a2), np.where(left, a1, a_new)
    # (u1, f1) now holds the best interior point among the last two evaluations.
    best_u = np.where(f1 >= f2, u1, u2)
    gap_hat = np.exp(best_u)
    ll_int, a_int, tau_int, conv_int = _profile(y, gap_hat[:, None], a_ws)
    ll_int, a_int, tau_int, conv_int = ll_int[:, 0], a_int[:, 0], tau_int[:, 0], conv_int[:, 0]
    # The grid point may beat the refinement when the maximum is at a grid edge.
    ll_gbest = ll_grid[rows, j]
    use_grid = ll_gbest > ll_int
    if use_grid.any():
        gap_g = gaps[rows, j]
        ll_gg, a_gg, tau_gg, conv_gg = _profile(y, gap_g[:, None], a_grid[rows, j][:, None])
        gap_hat = np.where(use_grid, gap_g, gap_hat)
        ll_int = np.where(use_grid, ll_gg[:, 0], ll_int)
        a_int = np.where(use_grid, a_gg[:, 0], a_int)
        tau_int = np.where(use_grid, tau_gg[:, 0], tau_int)
        conv_int = np.where(use_grid, conv_gg[:, 0], conv_int)
    grad = _profile_gradient(y, gap_hat, a_int)
    interior_ok = conv_int & (np.abs(grad) <= _GRADIENT_TOL * n) & (a_int > 1.0)

    # Best of interior / xi = -1 / Gumbel.
    cand = np.stack([ll_int, ll_m1, ll_g], axis=-1)
    cand = np.where(np.isnan(cand), -np.inf, cand)
    which = np.argmax(cand, axis=-1)
    shape = np.where(which == 0, -1.0 / a_int, np.where(which == 1, -1.0, 0.0))
    endpoint = np.where(which == 0, gap_hat, np.where(which == 1, 0.0, np.inf))
    scale = np.where(which == 0, tau_int / a_int, np.where(which == 1, tau_m1, sigma_g))
    loc = np.where(which == 0, gap_hat - tau_int, np.where(which == 1, -tau_m1, mu_g))
    loglik = cand[rows, which]
    converged = np.where(which == 0, interior_ok, np.where(which == 1, True, conv_g))
    return {
        "shape": shape,
        "loc": loc,
        "scale": scale,
        "endpoint": endpoint,
        "loglik": loglik,
        "converged": converged,
        "which": which,
        "gumbel": (mu_g, sigma_g, ll_g),
    }


def gev_fit_batch(X):
    """Restricted GEV maximum likelihood (``xi`` in ``[-1, 0]``) of every row of ``X``.

    Parameters
    ----------
    X : array-like of shape (B, n)
        ``B`` independent samples of size ``n >= 2``, fitted all at once.

    Returns
    -------
    result : dict of ndarray of shape (B,)
        Keys ``shape`` (Coles ``xi``), ``loc``, ``scale``, ``endpoint`` (``inf`` for a
        Gumbel fit), ``loglik``, ``converged`` and ``at_boundary`` (object array of
        ``None``, ``"xi=-1"`` or ``"xi=0"``). Rows with a non-finite value or zero
        spread give ``nan`` parameters and ``converged=False``.

    Notes
    -----
    Algorithm. Each row is standardised, ``y = (x - max x) / s`` with ``s`` a robust
    scale (1.4826 MAD, else the standard deviation), and everything is undone at the
    end (the log-likelihood shifts by ``-n log s``). For ``xi < 0`` and endpoint
    ``z > max y`` the substitution ``a = -1/xi >= 1``, ``d_i = z - y_i``,
    ``tau = sigma / (-xi)`` turns the GEV log-likelihood into the Weibull
    log-likelihood of ``d`` with shape ``a`` and scale ``tau``; maximising ``tau`` in
    closed form (``tau^a = mean(d^a)``) leaves the profile

        g(z, a) = n log a - n log mean(d^a) + (a - 1) sum(log d) - n,

    strictly concave in ``a`` (``g'' = -n/a^2 - n Var_w(log d) < 0``). For each ``z``
    the maximiser in ``a`` is 1 when ``g'(1) <= 0``, else a safeguarded Newton root.
    The endpoint is searched on a log-spaced grid of gaps ``z - max y`` (all rows and
    gaps in one array), then refined by golden-section search in ``log(gap)``. The
    result is compared with the two boundaries, both explicit: ``xi = -1``
    (``z = max y``, ``sigma = mean(z - y)``) and the Gumbel fit (``xi = 0``, a 1-D
    monotone root in ``sigma``); the largest likelihood wins.

    What is proved: the inner solve in ``a`` finds the global maximiser for each
    ``z`` (strict concavity), and the two boundaries are exact. What is assumed: the
    profile in ``z`` has its global maximum in the grid cell picked (it is unimodal
    in every case we met; the grid has 3 points per decade over ``[1e-6, 1e6]``
    robust scales); outside that range the profile equals the ``xi = -1`` or the
    Gumbel value to the stated accuracy. ``converged`` reports the inner Newton
    convergence and a final check of ``|d l_p / d log z|`` (envelope theorem).
    """
    X = np.atleast_2d(np.asarray(X, dtype=float))
    if X.ndim != 2 or X.shape[1] < 2:
        raise ValueError(f"X must be of shape (B, n) with n >= 2, got {X.shape}.")
    y, m, s, ok = _standardise(X)
    n = X.shape[1]
    with np.errstate(all="ignore"):
        r = _fit_standardised(y)
    nan = np.full(X.shape[0], np.nan)
    out = {
        "shape": np.where(ok, r["shape"], nan),
        "loc": np.where(ok, m + s * r["loc"], nan),
        "scale": np.where(ok, s * r["scale"], nan),
        "endpoint": np.where(ok, m + s * r["endpoint"], nan),
        "loglik": np.where(ok, r["loglik"] - n * np.log(s), nan),
        "converged": ok & r["converged"],
    }
    labels = np.array([None, "xi=-1", "xi=0"], dtype=object)
    at_boundary = labels[r["which"]]
    at_boundary[~ok] = None
    out["at_boundary"] = at_boundary
    return out


def gev_fit(x):
    """Restricted GEV maximum likelihood fit (``xi`` in ``[-1, 0]``) of one sample.

    Parameters
    ----------
    x : array-like of shape (n,)
        Block maxima, ``n >= 2``, finite, not all equal.

    Returns
    -------
    fit : GEVFit

    Raises
    ------
    ValueError
        If ``x`` is not 1-D, has fewer than two values, a non-finite value or zero
        spread.

    See Also
    --------
    gev_fit_batch : The same fit for many samples at once; its Notes give the
        algorithm and what it proves.

    Notes
    -----
    The restriction ``xi >= -1`` is needed: for ``xi < -1`` the likelihood is
    unbounded as the endpoint approaches the sample maximum, and unrestricted fits
    (scipy's among them) then report the sample maximum as the endpoint. The
    restriction ``xi <= 0`` encodes the Weibull-domain assumption; a Gumbel answer
    (``at_boundary="xi=0"``, infinite endpoint) means the data do not support a finite
    endpoint.

    Examples
    --------
    >>> from roacert.tail import gev_fit
    >>> from roacert.tail._gev import gev_rvs
    >>> x = gev_rvs(-0.5, 0.0, 1.0, size=500, random_state=0)
    >>> fit = gev_fit(x)
    >>> bool(-0.7 < fit.shape < -0.3)
    True
    """
    x = np.asarray(x, dtype=float)
    if x.ndim != 1 or x.size < 2:
        raise ValueError(f"x must be 1-D with at least 2 values, got shape {x.shape}.")
    if not np.isfinite(x).all():
        raise ValueError("x contains NaN or infinite values.")
    if np.ptp(x) == 0:
        raise ValueError("x has zero spread (all values equal): no GEV fit exists.")
    r = gev_fit_batch(x[None, :])
    return GEVFit(
        shape=float(r["shape"][0]),
        loc=float(r["loc"][0]),
        scale=float(r["scale"][0]),
        endpoint=float(r["endpoint"][0]),
        loglik=float(r["loglik"][0]),
        converged=bool(r["converged"][0]),
        at_boundary=r["at_boundary"][0],
    )
