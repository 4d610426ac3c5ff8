"""Upper confidence bounds on the right endpoint of a law from its block maxima.

Three bounds, all returned as :class:`EndpointBound`:

- :func:`profile_endpoint_bound`: profile likelihood of the GEV endpoint with the
  shape restricted to ``[-1, 0)``; ``+inf`` when a Gumbel tail cannot be excluded.
- :func:`order_statistic_bound`: the de Haan / Robson-Whitlock bound from the
  ``k`` largest maxima; no fit, valid also for ``xi < -1``.
- :func:`percentile_bootstrap_bound`: the non-parametric percentile bootstrap of
  the paper, kept to reproduce it; it is known to under-cover.
"""

import math
from dataclasses import dataclass

import numpy as np
from scipy import stats
from sklearn.utils import check_random_state

from roacert.tail._gev import (
    _a_guess,
    _fit_standardised,
    _profile,
    _standardise,
    gev_fit,
    gev_fit_batch,
)

__all__ = [
    "EndpointBound",
    "profile_endpoint_bound",
    "order_statistic_bound",
    "percentile_bootstrap_bound",
]

MIN_BLOCK_MAXIMA = 10
_GAP_RANGE_BOUND = (1e-8, 1e12)
_GAP_POINTS_PER_DECADE_BOUND = 8


@dataclass(frozen=True)
class EndpointBound:
    """An upper confidence bound on the right endpoint of the sampled law.

    Attributes
    ----------
    value : float
        The bound; ``inf`` when nothing finite can be stated.
    confidence : float
        Nominal one-sided confidence level.
    method : str
        ``"profile"``, ``"order_statistic"`` or ``"bootstrap"``.
    reason : str or None
        Why the bound is infinite; ``None`` when it is finite.
    critical_value : float or None
        Profile bound: the chi-square(1) quantile at ``1 - 2 alpha``.
    k : int or None
        Order-statistic bound: number of top maxima used.
    tail_exponent : float or None
        Order-statistic bound: the tail exponent ``a`` used.
    factor : float or None
        Order-statistic bound: ``r`` in ``M1 + r (M1 - Mk)``.
    """

    value: float
    confidence: float
    method: str
    reason: object = None
    critical_value: object = None
    k: object = None
    tail_exponent: object = None
    factor: object = None


def _as_sample(x):
    x = np.asarray(x, dtype=float)
    if x.ndim == 2 and x.shape[1] == 1:
        x = x[:, 0]
    if x.ndim != 1:
        raise ValueError(f"x must be 1-D (one block maximum per entry), got shape {x.shape}.")
    return x


def _check_confidence(confidence):
    if not (0.0 < confidence < 1.0):
        raise ValueError(f"confidence must lie in (0, 1), got {confidence!r}.")


def _hard_degenerate_reason(x):
    """Why ``x`` supports no bound at all (non-finite values, too few maxima), else None."""
    x = np.asarray(x, dtype=float)
    if not np.isfinite(x).all():
        return "the block maxima contain NaN or infinite values"
    if x.size < MIN_BLOCK_MAXIMA:
        return f"too few block maxima (n < {MIN_BLOCK_MAXIMA})"
    return None


def _degenerate_reason(x):
    """Return a sentence saying why ``x`` cannot support a finite bound, else None.

    A GEV is a continuous law: a sample with exact ties at its maximum, or with few
    distinct values, has atoms and the model does not apply (typically chains that
    end on the same local maximum); such data get no finite bound from this module.
    """
    x = np.asarray(x, dtype=float)
    reason = _hard_degenerate_reason(x)
    if reason is not None:
        return reason
    if np.ptp(x) == 0:
        return ("all block maxima are equal (zero spread): the sample is an atom, "
                "not a GEV sample")
    n_distinct = np.unique(x).size
    if n_distinct < MIN_BLOCK_MAXIMA:
        return (f"too few distinct block maxima ({n_distinct} < {MIN_BLOCK_MAXIMA}): "
                "the sample has atoms and a GEV, a continuous law, does not fit it")
    if np.count_nonzero(x == x.max()) > 1:
        return ("the sample maximum is tied (an atom at the top of the sample): "
                "a GEV, a continuous law, does not fit it")
    return None


def profile_endpoint_bound(x, confidence=0.99):
    """Profile-likelihood upper confidence bound on the GEV right endpoint.

    Parameters
    ----------
    x : array-like of shape (n,)
        Independent block maxima.
    confidence : float, default=0.99
        One-sided confidence level ``1 - alpha``.

    Returns
    -------
    bound : EndpointBound
        ``value`` is the largest endpoint ``z`` with
        ``2 [l_hat - l_p(z)] <= chi2_1^{-1}(1 - 2 alpha)``, or ``inf`` with a
        ``reason``.

    See Also
    --------
    order_statistic_bound : A fit-free bound, valid for ``xi < -1`` too.

    Notes
    -----
    ``l_p(z)`` maximises the GEV log-likelihood over ``sigma`` and ``xi`` in
    ``[-1, 0)`` with the endpoint ``z = mu - sigma / xi`` held fixed (see
    :func:`roacert.tail._gev.gev_fit_batch`); ``l_hat`` is the restricted maximum
    over ``xi`` in ``[-1, 0]``, the Gumbel fit included. The critical value is the
    chi-square(1) quantile at ``1 - 2 alpha`` (5.41 at 99%, 13.83 at 99.99%): the
    one-sided signed-root likelihood-ratio interval. If the Gumbel fit (``xi = 0``,
    no endpoint) lies inside the cut the data cannot exclude an unbounded tail and
    the bound is ``+inf``.

    Assumed: the block maxima are independent and GEV distributed with
    ``xi <= 0``, and the likelihood-ratio statistic is close to its chi-square
    limit. That limit is *not* proved here for ``xi <= -1/2`` (the non-regular
    range, Smith 1985), and measured it under-covers there: with 500 repetitions
    per cell (log in git history, commit cd8244c, file
    ``benchmarks/results/coverage_profile_500_*.log``), 0.93-0.98
    for a nominal 0.99 and 0.62-0.80 for a nominal 0.9 at ``xi`` in
    ``{-0.7, -1}`` (``n`` in 50-200), 0.98-0.99 and 0.83-0.87 at ``xi = -0.3``,
    0.98-1.00 at ``xi = -1.5``. Do not certify with this bound alone; the
    estimator's default combines it with the order-statistic bound. Proved by
    construction: the bound is at least the restricted MLE of the endpoint and at
    least the sample maximum.
    The crossing is found on a log-spaced grid of gaps (8 per decade, from ``1e-8``
    to ``1e12`` robust scales above the sample maximum) then by batched
    bisection; a profile that dips out of the cut and back in between two grid
    points would be missed.

    Examples
    --------
    >>> from roacert.tail import profile_endpoint_bound
    >>> from roacert.tail._gev import gev_rvs
    >>> x = gev_rvs(-0.5, 0.0, 1.0, size=200, random_state=0)
    >>> b = profile_endpoint_bound(x, confidence=0.99)
    >>> bool(b.value > x.max())
    True
    """
    x = _as_sample(x)
    _check_confidence(confidence)
    alpha = 1.0 - confidence
    crit = float(stats.chi2.ppf(max(1.0 - 2.0 * alpha, 0.0), 1))
    reason = _degenerate_reason(x)
    if reason is not None:
        return EndpointBound(math.inf, confidence, "profile", reason, critical_value=crit)
    value, reason = _profile_bound_standardised(x, crit)
    return EndpointBound(value, confidence, "profile", reason, critical_value=crit)


def _profile_bound_standardised(x, crit):
    y, m, s, ok = _standardise(x[None, :])
    n = x.size
    with np.errstate(all="ignore"):
        r = _fit_standardised(y)
        l_hat = r["loglik"][0]
        cut = l_hat - crit / 2.0
        mu_g, sigma_g, ll_g = r["gumbel"]
        if ll_g[0] >= cut:
            return math.inf, ("a Gumbel fit (xi = 0, no finite endpoint) lies within the "
                              "profile-likelihood cut: a heavy tail cannot be excluded at "
                              "this confidence")
        lo, hi = np.log10(_GAP_RANGE_BOUND[0]), np.log10(_GAP_RANGE_BOUND[1])
        n_grid = int(round((hi - lo) * _GAP_POINTS_PER_DECADE_BOUND)) + 1
        gaps = np.logspace(lo, hi, n_grid)[None, :]
        ll, a, _, _ = _profile(y, gaps, _a_guess(gaps, mu_g, sigma_g))
        inside = ll[0] >= cut
        # Largest point known to be inside the cut: the MLE, a grid point, or gap 0
        # (the xi = -1 value at z = max x).
        tau_m1 = -y[0].mean()
        ll_m1 = -n * np.log(tau_m1) - n
        lo_gap = 0.0 if ll_m1 >= cut else np.nan
        if r["which"][0] == 0:
            lo_gap = np.nanmax([lo_gap, r["endpoint"][0]])
        if inside.any():
            lo_gap = np.nanmax([lo_gap, gaps[0, np.flatnonzero(inside)[-1]]])
        if np.isnan(lo_gap):  # cannot happen: the MLE is inside its own cut
            return math.inf, "the profile-likelihood search found no endpoint inside the cut"
        above = gaps[0] > lo_gap
        if not above.any():
            return math.inf, ("the profile likelihood stays within the cut over the whole "
                              "searched range of endpoints")
        hi_gap = gaps[0, np.flatnonzero(above)[0]]
        a_ws = a[0, np.flatnonzero(above)[0]]
        # Batched bisection: 15 interior points per round, 14 rounds (>= 54 bits).
        for _ in range(14):
            if lo_gap > 0:
                pts = np.geomspace(lo_gap, hi_gap, 17)[1:-1]
            else:
                pts = np.linspace(lo_gap, hi_gap, 17)[1:-1]
            llp, ap, _, _ = _profile(y, pts[None, :], np.full((1, pts.size), a_ws))
            ins = llp[0] >= cut
            # Largest inside point, and the next point above it.
            if ins.any():
                j = np.flatnonzero(ins)[-1]
                lo_gap = pts[j]
                if j + 1 < pts.size:
                    hi_gap = pts[j + 1]
            else:
                hi_gap = pts[0]
            a_ws = float(ap[0, min(np.flatnonzero(ins)[-1] if ins.any() else 0, pts.size - 1)])
            if hi_gap - lo_gap <= 1e-14 * max(hi_gap, 1e-300):
                break
    return float(m[0] + s[0] * hi_gap), None


def default_k(n):
    """Default number of top maxima for the order-statistic bound."""
    return int(min(10, max(2, n // 10)))


def order_statistic_factor(k, tail_exponent, confidence):
    """``r = 1 / [(1 - delta^(1/(k-1)))^(-1/a) - 1]`` with ``delta = 1 - confidence``."""
    delta = 1.0 - confidence
    a = float(tail_exponent)
    if math.isinf(a):
        return math.inf
    base = -math.log1p(-(delta ** (1.0 / (k - 1))))  # -log(1 - delta^(1/(k-1))) > 0
    denom = math.expm1(base / a)
    return math.inf if denom <= 0 else 1.0 / denom


def order_statistic_bound(x, confidence=0.99, k=None, tail_exponent=None, allow_atoms=False):
    """Order-statistic (de Haan / Robson-Whitlock type) upper bound on the endpoint.

    Parameters
    ----------
    x : array-like of shape (n,)
        Independent block maxima.
    confidence : float, default=0.99
        One-sided confidence level ``1 - delta``.
    k : int, default=None
        Number of top maxima, ``2 <= k <= n``; default ``min(10, max(2, n // 10))``.
    tail_exponent : float, default=None
        ``a`` in ``P(Y > y* - eps) ~ eps^a`` (``a = -1/xi`` for a GEV); default is
        the plug-in ``-1/xi_hat`` of the restricted fit (``a >= 1``; ``inf`` and so an
        infinite bound when the fit is Gumbel).
    allow_atoms : bool, default=False
        Accept ties and few distinct values (atoms) when ``tail_exponent`` is
        given. An atom at the top of the law is a tail exponent of 0, below any
        ``a > 0``, so the bound stays conservative (it is ``M1`` when the ``k``
        largest maxima are tied); non-finite values and ``n < 10`` are still
        refused. Ignored without ``tail_exponent`` (the plug-in exponent needs a
        GEV fit, which atoms do not support).

    Returns
    -------
    bound : EndpointBound
        ``value = M1 + r (M1 - Mk)`` with ``M1 >= ... >= Mk`` the ``k`` largest maxima
        and ``r = 1 / [(1 - delta^(1/(k-1)))^(-1/a) - 1]``.

    Notes
    -----
    Assumed: the maxima are independent, the law has a finite endpoint ``z*`` and a
    tail ``P(Y > z* - eps) = C eps^a`` exactly near the top (regular variation with
    index ``a`` at the endpoint). Under that assumption, ``(z* - M1) / (z* - Mk)`` is
    approximately the ``(k-1)``-th power-root of a Beta variable, which yields the
    stated ``r`` (de Haan 1981; Robson and Whitlock 1964); the level is exact only in
    the limit of large ``n`` with ``k`` fixed. No GEV fit is needed and ``xi < -1`` is
    covered. ``r`` grows with ``a``, so an upper bound on ``a`` (for a smooth maximum
    on the boundary of a ``d``-dimensional set, ``a = (d + 1)/2``) gives a conservative
    bound; the plug-in ``a`` is not conservative and its level is a measured fact
    (``python -m benchmarks coverage --quick --only synthetic``,
    ``order_stat(plug-in a)``: 0.74 for a nominal 0.9 at ``xi = -0.3`` with 50
    maxima; ``benchmarks/results/coverage_synthetic.log``), not a theorem.

    Examples
    --------
    >>> import numpy as np
    >>> from roacert.tail import order_statistic_bound
    >>> x = np.linspace(0.0, 1.0, 50)
    >>> b = order_statistic_bound(x, confidence=0.99, k=5, tail_exponent=1.0)
    >>> round(b.value, 3)
    1.177
    """
    x = _as_sample(x)
    _check_confidence(confidence)
    n = x.size
    if allow_atoms and tail_exponent is not None:
        reason = _hard_degenerate_reason(x)
    else:
        reason = _degenerate_reason(x)
    k_used = default_k(n) if k is None else int(k)
    if reason is not None:
        return EndpointBound(math.inf, confidence, "order_statistic", reason, k=k_used,
                             tail_exponent=tail_exponent)
    if not 2 <= k_used <= n:
        raise ValueError(f"k must satisfy 2 <= k <= n = {n}, got {k_used}.")
    if tail_exponent is None:
        fit = gev_fit(x)
        a = math.inf if fit.shape >= 0 else -1.0 / fit.shape
    else:
        a = float(tail_exponent)
        if not a > 0:
            raise ValueError(f"tail_exponent must be > 0, got {tail_exponent!r}.")
    r = order_statistic_factor(k_used, a, confidence)
    top = np.sort(x)[::-1]
    m1, mk = top[0], top[k_used - 1]
    if math.isinf(r):
        return EndpointBound(math.inf, confidence, "order_statistic",
                             "the plug-in tail exponent is infinite (Gumbel fit): a heavy "
                             "tail cannot be excluded", k=k_used, tail_exponent=a, factor=r)
    return EndpointBound(float(m1 + r * (m1 - mk)), confidence, "order_statistic", None,
                         k=k_used, tail_exponent=a, factor=r)


def percentile_bootstrap_bound(x, confidence=0.99, n_resamples=1000, random_state=None):
    """The paper's non-parametric percentile bootstrap of the GEV endpoint.

    **Kept only to reproduce the paper; it under-covers and must not be used to
    certify.**

    Parameters
    ----------
    x : array-like of shape (n,)
        Independent block maxima.
    confidence : float, default=0.99
        Nominal level: the bound is the ``confidence`` quantile of the resampled
        endpoints.
    n_resamples : int, default=1000
        Number of bootstrap resamples, all fitted at once by
        :func:`roacert.tail._gev.gev_fit_batch`.
    random_state : None, int or numpy.random.RandomState, default=None
        Seed or generator (through :func:`sklearn.utils.check_random_state`).

    Returns
    -------
    bound : EndpointBound

    Notes
    -----
    The bootstrap of a sample maximum is inconsistent (Bickel and Freedman 1981): a
    resample contains the sample maximum with probability about ``1 - 1/e``, so the
    resampled endpoints cluster near it. Measured coverage of the nominal 99% bound
    with 50 maxima is 0.90, 0.82 and 0.04 at ``xi = -0.3, -0.7, -1.5`` (200
    resamples, 50 repetitions; ``benchmarks/results/coverage_synthetic.log``). Nothing
    is proved about this bound. Resamples whose fit fails (zero spread) or is
    Gumbel count as ``+inf``.
    """
    x = _as_sample(x)
    _check_confidence(confidence)
    reason = _degenerate_reason(x)
    if reason is not None:
        return EndpointBound(math.inf, confidence, "bootstrap", reason)
    rng = check_random_state(random_state)
    n = x.size
    idx = rng.randint(0, n, size=(int(n_resamples), n))
    res = gev_fit_batch(x[idx])
    ends = np.where(np.isnan(res["endpoint"]), np.inf, res["endpoint"])
    ends.sort()
    value = float(ends[max(int(math.ceil(confidence * ends.size)) - 1, 0)])
    reason = None if math.isfinite(value) else (
        "the bootstrap quantile falls on resamples without a finite endpoint")
    return EndpointBound(value, confidence, "bootstrap", reason)
