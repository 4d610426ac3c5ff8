"""Peaks over threshold: a generalised Pareto (GPD) endpoint bound on raw values.

A cross-check of the block-maxima bounds, computed from the raw per-chain values
instead of their block maxima. It is never the default bound.

Sign convention: the GPD survival function of an excess ``y = x - u > 0`` over the
threshold ``u`` is ``(1 + xi y / sigma)^(-1 / xi)``, with the same ``xi`` as the GEV of
the block maxima (Coles 2001, section 4.2; :data:`scipy.stats.genpareto` uses
``c = xi``, unlike :data:`scipy.stats.genextreme`). ``xi < 0`` has the finite
endpoint ``u + sigma / (-xi)``.
"""

import math
from dataclasses import dataclass

import numpy as np
from scipy import stats

from roacert.tail._bounds import EndpointBound, _as_sample, _check_confidence, _degenerate_reason

__all__ = ["GPDFit", "gpd_fit", "gpd_endpoint_bound", "default_n_exceedances"]

_GAP_RANGE = (1e-9, 1e9)  # endpoint gap above the largest excess, in units of it
_GAP_POINTS_PER_DECADE = 16


@dataclass(frozen=True)
class GPDFit:
    """Restricted GPD maximum likelihood fit of the excesses over a threshold.

    Attributes
    ----------
    shape : float
        ``xi`` in ``[-1, 0]`` (Coles sign convention, ``scipy.stats.genpareto``'s ``c``).
    scale : float
        ``sigma > 0``.
    threshold : float
        ``u``: the ``(k + 1)``-th largest value.
    endpoint : float
        ``u + sigma / (-xi)``; ``inf`` for the exponential fit (``xi = 0``).
    loglik : float
        Maximised log-likelihood of the ``k`` excesses, in the units of the data.
    n_exceedances : int
        ``k``.
    at_boundary : {None, "xi=-1", "xi=0"}
    """

    shape: float
    scale: float
    threshold: float
    endpoint: float
    loglik: float
    n_exceedances: int
    at_boundary: object = None


def default_n_exceedances(n):
    """Default number of exceedances: 10% of the values, between 20 and 500."""
    return int(max(min(n // 10, 500), min(20, n - 1)))


def _excesses(x, k):
    x = _as_sample(x)
    n = x.size
    if k is None:
        k = default_n_exceedances(n)
    k = int(k)
    if not 2 <= k < n:
        raise ValueError(f"n_exceedances must satisfy 2 <= k < n = {n}, got {k}.")
    top = np.sort(x)[::-1][: k + 1]
    return top, k


def _profile_loglik(y, tau):
    """Profile log-likelihood of standardised excesses ``y`` (rows) at endpoints ``tau``.

    For ``xi < 0`` put ``a = -1/xi`` and ``tau = sigma a`` (the endpoint above the
    threshold): the excesses have density ``(a / tau) (1 - y / tau)^(a - 1)`` on
    ``[0, tau]``, and for fixed ``tau`` the likelihood is maximised in closed form by
    ``a = -k / S`` with ``S = sum(log(1 - y_i / tau))``, restricted to ``a >= 1``.

    Parameters
    ----------
    y : ndarray of shape (k,)
    tau : ndarray of shape (Z,), all ``>= max(y)``

    Returns
    -------
    loglik, a : ndarrays of shape (Z,)
    """
    k = y.size
    with np.errstate(divide="ignore", invalid="ignore"):
        S = np.log1p(-y[None, :] / tau[:, None]).sum(axis=-1)  # <= 0, -inf at tau = max y
        a_hat = -k / S
        a = np.where(a_hat >= 1.0, a_hat, 1.0)
        ll_int = k * np.log(a) - k * np.log(tau) - k - S
        ll = np.where(a_hat >= 1.0, ll_int, -k * np.log(tau))
    ll = np.where(np.isnan(ll), -np.inf, ll)
    return ll, a


def _fit_standardised(y):
    """Restricted MLE of excesses ``y`` scaled so that ``max(y) = 1``."""
    k = y.size
    ll_exp = -k * np.log(y.mean()) - k
    gaps = np.logspace(np.log10(_GAP_RANGE[0]), np.log10(_GAP_RANGE[1]),
                       int(round(np.log10(_GAP_RANGE[1] / _GAP_RANGE[0])
                                 * _GAP_POINTS_PER_DECADE)) + 1)
    ll, a = _profile_loglik(y, 1.0 + gaps)
    j = int(np.argmax(ll))
    # Golden-section refinement in log(gap) over the neighbouring cell(s).
    lo = np.log(gaps[max(j - 1, 0)])
    hi = np.log(gaps[min(j + 1, gaps.size - 1)])
    r = (np.sqrt(5.0) - 1.0) / 2.0
    u1, u2 = hi - r * (hi - lo), lo + r * (hi - lo)
    f1 = _profile_loglik(y, np.array([1.0 + np.exp(u1)]))[0][0]
    f2 = _profile_loglik(y, np.array([1.0 + np.exp(u2)]))[0][0]
    for _ in range(60):
        if f1 >= f2:
            hi, u2, f2 = u2, u1, f1
            u1 = hi - r * (hi - lo)
            f1 = _profile_loglik(y, np.array([1.0 + np.exp(u1)]))[0][0]
        else:
            lo, u1, f1 = u1, u2, f2
            u2 = lo + r * (hi - lo)
            f2 = _profile_loglik(y, np.array([1.0 + np.exp(u2)]))[0][0]
    u_best = u1 if f1 >= f2 else u2
    tau_best = 1.0 + np.exp(u_best)
    ll_best, a_best = _profile_loglik(y, np.array([tau_best]))
    ll_best, a_best = float(ll_best[0]), float(a_best[0])
    if ll[j] > ll_best:
        tau_best, ll_best, a_best = 1.0 + gaps[j], float(ll[j]), float(a[j])
    # xi = -1 exactly: tau = max y = 1, ll = -k log 1 = 0.
    ll_m1 = 0.0
    cand = [(ll_best, "interior"), (ll_m1, "xi=-1"), (ll_exp, "xi=0")]
    # At a = 1 the profile is -k log(tau) < 0 for tau > 1, so an interior winner
    # always has a > 1.
    best_ll, which = max(cand, key=lambda c: c[0])
    if which == "interior":
        shape, tau = -1.0 / a_best, tau_best
    elif which == "xi=-1":
        shape, tau = -1.0, 1.0
    else:
        shape, tau = 0.0, math.inf
    return {"shape": shape, "tau": tau, "loglik": best_ll, "ll_exp": ll_exp, "which": which}


def gpd_fit(x, n_exceedances=None):
    """Restricted GPD maximum likelihood fit (``xi`` in ``[-1, 0]``) of the top values.

    Parameters
    ----------
    x : array-like of shape (n,)
        Raw values (one per independent chain, not block maxima).
    n_exceedances : int, default=None
        ``k``, the number of top values whose excesses over the ``(k + 1)``-th largest
        are fitted; default :func:`default_n_exceedances`.

    Returns
    -------
    fit : GPDFit

    Raises
    ------
    ValueError
        If the top ``k + 1`` values are degenerate (see
        :func:`roacert.tail.profile_endpoint_bound`) or ``k`` is out of range.

    Notes
    -----
    The profile likelihood of the endpoint is closed form (see
    :func:`_profile_loglik`), so the fit is a grid search over the endpoint
    (16 points per decade of the gap above the largest excess, ``1e-9`` to ``1e9``
    times it) refined by golden-section search, compared with both boundaries:
    ``xi = -1`` (endpoint at the sample maximum, uniform excesses) and the
    exponential fit (``xi = 0``, no endpoint). No iterative solver, no scipy fit.

    Examples
    --------
    >>> import numpy as np
    >>> from roacert.tail import gpd_fit
    >>> rng = np.random.default_rng(0)
    >>> x = -rng.uniform(size=2000) ** 2  # P(X > -e) = e^(1/2): xi = -2
    >>> gpd_fit(x, n_exceedances=200).shape
    -1.0
    """
    top, k = _excesses(x, n_exceedances)
    reason = _degenerate_reason(top)
    if reason is not None:
        raise ValueError(f"no GPD fit: {reason}.")
    u = top[-1]
    y = top[:-1] - u
    s = y.max()
    r = _fit_standardised(y / s)
    shape = r["shape"]
    if r["which"] == "xi=0":
        scale = s * float(np.mean(y / s))
        endpoint = math.inf
    else:
        scale = s * r["tau"] * (-shape)
        endpoint = u + s * r["tau"]
    return GPDFit(shape=float(shape), scale=float(scale), threshold=float(u),
                  endpoint=float(endpoint), loglik=float(r["loglik"] - k * np.log(s)),
                  n_exceedances=k,
                  at_boundary=None if r["which"] == "interior" else r["which"])


def gpd_endpoint_bound(x, confidence=0.99, n_exceedances=None):
    """Profile-likelihood upper bound on the endpoint from peaks over a threshold.

    Parameters
    ----------
    x : array-like of shape (n,)
        Raw values, one per independent chain.
    confidence : float, default=0.99
        One-sided confidence level ``1 - alpha``.
    n_exceedances : int, default=None
        Number of top values used; default :func:`default_n_exceedances`.

    Returns
    -------
    bound : EndpointBound
        ``method="pot"``; ``value`` is the largest endpoint ``z`` with
        ``2 [l_hat - l_p(z)] <= chi2_1^{-1}(1 - 2 alpha)``, ``inf`` with a ``reason``
        when the exponential fit (``xi = 0``) lies inside that cut or the top values
        are degenerate.

    See Also
    --------
    profile_endpoint_bound : The same construction on block maxima (the default).

    Notes
    -----
    A cross-check, **not** a certificate: it assumes the ``k`` largest of ``n``
    independent values are the top order statistics of a law whose excesses over the
    ``(k + 1)``-th largest are GPD with ``xi`` in ``[-1, 0]`` (Pickands 1975), which
    holds only asymptotically (``k -> inf``, ``k / n -> 0``) and is not tested here;
    the threshold is random, and the chi-square calibration of the likelihood ratio
    is asymptotic and not proved for ``xi <= -1/2`` (Smith 1985). It reads the raw
    chain values, so it uses information the block maxima discard; a large
    disagreement with the block-maxima bound is a hint that one of the two tail
    models is wrong.

    Examples
    --------
    >>> import numpy as np
    >>> from roacert.tail import gpd_endpoint_bound
    >>> rng = np.random.default_rng(1)
    >>> x = -rng.uniform(size=5000) ** 1.5  # endpoint 0
    >>> b = gpd_endpoint_bound(x, confidence=0.99)
    >>> bool(b.value >= x.max())
    True
    """
    _check_confidence(confidence)
    alpha = 1.0 - confidence
    crit = float(stats.chi2.ppf(max(1.0 - 2.0 * alpha, 0.0), 1))
    x = _as_sample(x)
    if not np.isfinite(x).all():
        return EndpointBound(math.inf, confidence, "pot",
                             "the values contain NaN or infinite values", critical_value=crit)
    if x.size < 11:
        return EndpointBound(math.inf, confidence, "pot",
                             "too few values for peaks over a threshold (n < 11)",
                             critical_value=crit)
    top, k = _excesses(x, n_exceedances)
    reason = _degenerate_reason(top)
    if reason is not None:
        return EndpointBound(math.inf, confidence, "pot", reason, critical_value=crit, k=k)
    u = top[-1]
    y = top[:-1] - u
    s = y.max()
    y = y / s
    r = _fit_standardised(y)
    cut = r["loglik"] - crit / 2.0
    if r["ll_exp"] >= cut:
        return EndpointBound(math.inf, confidence, "pot",
                             "an exponential excess law (xi = 0, no finite endpoint) lies "
                             "within the profile-likelihood cut", critical_value=crit, k=k)
    gaps = np.logspace(np.log10(_GAP_RANGE[0]), np.log10(_GAP_RANGE[1]) + 3,
                       int(round((np.log10(_GAP_RANGE[1] / _GAP_RANGE[0]) + 3)
                                 * _GAP_POINTS_PER_DECADE)) + 1)
    ll, _ = _profile_loglik(y, 1.0 + gaps)
    inside = ll >= cut
    lo_gap = 0.0
    if r["which"] != "xi=0":
        lo_gap = max(lo_gap, r["tau"] - 1.0)
    if inside.any():
        lo_gap = max(lo_gap, gaps[np.flatnonzero(inside)[-1]])
    above = gaps > lo_gap
    if not above.any():
        return EndpointBound(math.inf, confidence, "pot",
                             "the profile likelihood stays within the cut over the whole "
                             "searched range of endpoints", critical_value=crit, k=k)
    hi_gap = gaps[np.flatnonzero(above)[0]]
    for _ in range(12):  # 15 interior points per round: > 45 bits
        pts = np.linspace(lo_gap, hi_gap, 17)[1:-1]
        ins = _profile_loglik(y, 1.0 + pts)[0] >= cut
        if ins.any():
            j = np.flatnonzero(ins)[-1]
            lo_gap = pts[j]
            if j + 1 < pts.size:
                hi_gap = pts[j + 1]
        else:
            hi_gap = pts[0]
        if hi_gap - lo_gap <= 1e-13 * (1.0 + hi_gap):
            break
    return EndpointBound(float(u + s * (1.0 + hi_gap)), confidence, "pot", None,
                         critical_value=crit, k=k)
