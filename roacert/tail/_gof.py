"""Goodness of fit of a fitted GEV, calibrated by a parametric bootstrap.

The classical Kolmogorov-Smirnov, Cramer-von Mises and Anderson-Darling p-values
assume the law is known. With fitted parameters plugged in they are far too large
(measured size 0-0.02 at the 5% level and power 0.00 against a two-population
mixture, ``python -m benchmarks coverage --only gof``, column ``KS plug-in``), so this module
never uses them: the null distribution of each statistic is simulated by drawing
samples from the fitted GEV and *refitting each one* with the same estimator.
"""

from dataclasses import dataclass

import numpy as np
from sklearn.utils import check_random_state

from roacert.tail._gev import GEVFit, gev_cdf, gev_fit, gev_fit_batch, gev_rvs

__all__ = ["GOFResult", "gof_statistic", "gof_pvalue", "gof_pvalues"]

_STATISTICS = ("ks", "cvm", "ad")


@dataclass(frozen=True)
class GOFResult:
    """A goodness-of-fit statistic and its parametric-bootstrap p-value.

    Attributes
    ----------
    statistic : float
        Observed value of the statistic (larger means worse fit).
    pvalue : float
        ``(1 + #{T* >= T}) / (1 + n_boot)``.
    name : str
        ``"ks"``, ``"cvm"`` or ``"ad"``.
    n_boot : int
        Number of simulated refits.
    """

    statistic: float
    pvalue: float
    name: str
    n_boot: int


def _edf_statistics(u, statistic):
    """Statistic of probability-integral transforms ``u`` (rows), shape (B,)."""
    u = np.sort(np.asarray(u, dtype=float), axis=-1)
    n = u.shape[-1]
    i = np.arange(1, n + 1)
    if statistic == "ks":
        return np.maximum((i / n - u).max(axis=-1), (u - (i - 1) / n).max(axis=-1))
    if statistic == "cvm":
        return 1.0 / (12 * n) + ((u - (2 * i - 1) / (2 * n)) ** 2).sum(axis=-1)
    # Anderson-Darling; u is clipped away from 0 and 1 (a fit with endpoint at the
    # sample maximum gives u = 1 there), identically for the data and the simulations.
    eps = 1e-12
    uc = np.clip(u, eps, 1.0 - eps)
    s = ((2 * i - 1) * (np.log(uc) + np.log1p(-uc[..., ::-1]))).sum(axis=-1)
    return -n - s / n


def gof_statistic(x, fit, statistic="cvm"):
    """EDF statistic of ``x`` against a fitted GEV (no p-value).

    Parameters
    ----------
    x : array-like of shape (n,)
        Block maxima.
    fit : GEVFit
        Fitted law.
    statistic : {"ks", "cvm", "ad"}, default="cvm"

    Returns
    -------
    value : float
    """
    if statistic not in _STATISTICS:
        raise ValueError(f"statistic must be one of {_STATISTICS}, got {statistic!r}.")
    u = gev_cdf(np.asarray(x, dtype=float), fit.shape, fit.loc, fit.scale)
    return float(_edf_statistics(u[None, :], statistic)[0])


def gof_pvalue(x, fit=None, statistic="cvm", n_boot=199, random_state=None):
    """Goodness-of-fit p-value of a restricted GEV fit, by parametric bootstrap.

    Parameters
    ----------
    x : array-like of shape (n,)
        Block maxima.
    fit : GEVFit, default=None
        The fit of ``x`` by :func:`roacert.tail.gev_fit`; computed when ``None``. It
        must be that estimator's fit of ``x``: the calibration refits every simulated
        sample the same way.
    statistic : {"ks", "cvm", "ad"}, default="cvm"
        Kolmogorov-Smirnov, Cramer-von Mises or Anderson-Darling.
    n_boot : int, default=199
        Number of simulated samples (each refitted; all in one batched fit).
    random_state : None, int or numpy.random.RandomState, default=None
        Seed or generator (through :func:`sklearn.utils.check_random_state`).

    Returns
    -------
    result : GOFResult
        ``pvalue = (1 + #{T* >= T}) / (1 + n_boot)``.

    Notes
    -----
    Proved: if the fitted model were the true law and the statistic's null law did
    not depend on the parameters, the p-value would be exactly super-uniform. What
    is assumed: that the parametric bootstrap (simulate from the fit, refit, recompute)
    approximates the statistic's null law at the true parameters, which holds
    asymptotically for regular models and was measured to give size 0.01-0.09 at
    the 5% level under GEV and Gumbel data (``python -m benchmarks coverage --quick
    --only gof --reps 120``). The restriction ``xi`` in
    ``[-1, 0]`` is part of the model being tested.

    A passing test does **not** show that the sampler saw every basin: a thin region
    that no chain visits is invisible to the fit and to this test ("an estimate of a
    bound is not a bound", Goodfellow 2018). Report coverage evidence separately
    (independent chains, how many distinct maxima were found and how often).

    Examples
    --------
    >>> from roacert.tail import gof_pvalue
    >>> from roacert.tail._gev import gev_rvs
    >>> x = gev_rvs(-0.4, 0.0, 1.0, size=100, random_state=1)
    >>> res = gof_pvalue(x, statistic="cvm", n_boot=99, random_state=0)
    >>> bool(0.0 < res.pvalue <= 1.0)
    True
    """
    if statistic not in _STATISTICS:
        raise ValueError(f"statistic must be one of {_STATISTICS}, got {statistic!r}.")
    return gof_pvalues(x, fit, (statistic,), n_boot, random_state)[statistic]


def gof_pvalues(x, fit=None, statistics=_STATISTICS, n_boot=199, random_state=None):
    """Several goodness-of-fit p-values from one set of simulated refits.

    Parameters
    ----------
    x : array-like of shape (n,)
        Block maxima.
    fit : GEVFit, default=None
        The fit of ``x`` by :func:`roacert.tail.gev_fit`; computed when ``None``.
    statistics : sequence of {"ks", "cvm", "ad"}, default=("ks", "cvm", "ad")
    n_boot : int, default=199
    random_state : None, int or numpy.random.RandomState, default=None

    Returns
    -------
    results : dict of str to GOFResult
        One entry per statistic. With the same ``random_state``, each entry equals
        :func:`gof_pvalue` for that statistic (the simulations do not depend on the
        statistic).

    See Also
    --------
    gof_pvalue : One statistic; its Notes say what is proved and assumed.
    """
    statistics = tuple(statistics)
    for st in statistics:
        if st not in _STATISTICS:
            raise ValueError(f"statistic must be one of {_STATISTICS}, got {st!r}.")
    x = np.asarray(x, dtype=float)
    if x.ndim != 1:
        raise ValueError(f"x must be 1-D, got shape {x.shape}.")
    if fit is None:
        fit = gev_fit(x)
    if not isinstance(fit, GEVFit):
        raise TypeError("fit must be a GEVFit (from roacert.tail.gev_fit).")
    n_boot = int(n_boot)
    if n_boot < 1:
        raise ValueError(f"n_boot must be >= 1, got {n_boot}.")
    rng = check_random_state(random_state)
    seed = rng.randint(np.iinfo(np.int32).max)
    sims = gev_rvs(fit.shape, fit.loc, fit.scale, size=(n_boot, x.size),
                   random_state=np.random.default_rng(seed))
    refit = gev_fit_batch(sims)
    u_sim = gev_cdf(sims, refit["shape"][:, None], refit["loc"][:, None],
                    refit["scale"][:, None])
    u_obs = gev_cdf(x, fit.shape, fit.loc, fit.scale)[None, :]
    out = {}
    for st in statistics:
        t_obs = float(_edf_statistics(u_obs, st)[0])
        t_sim = _edf_statistics(u_sim, st)
        # A failed refit (nan) counts against the fit: it is treated as T* < T, which
        # lowers the p-value (a NaN observed statistic gives the smallest one), so a
        # fit the simulation could not check never passes on that account
        exceed = np.count_nonzero(t_sim >= t_obs)
        out[st] = GOFResult(t_obs, float((1.0 + exceed) / (1.0 + n_boot)), st, n_boot)
    return out
