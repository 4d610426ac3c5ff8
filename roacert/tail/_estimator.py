"""scikit-learn estimator: GEV fit of block maxima and an upper bound on the endpoint."""

import math
from numbers import Integral, Real

import numpy as np
from sklearn.base import BaseEstimator, DensityMixin, _fit_context
from sklearn.utils import check_random_state
from sklearn.utils._param_validation import Interval, StrOptions
from sklearn.utils.validation import check_array, check_is_fitted, validate_data

from roacert.tail._base import BaseTailEstimator
from roacert.tail._bounds import (
    _degenerate_reason,
    _hard_degenerate_reason,
    default_k,
    order_statistic_bound,
    percentile_bootstrap_bound,
    profile_endpoint_bound,
)
from roacert.tail._gev import gev_fit, gev_logpdf
from roacert.tail._gof import gof_pvalue, gof_statistic
from roacert.tail._pot import gpd_endpoint_bound, gpd_fit

__all__ = ["GEVTailEstimator"]


class GEVTailEstimator(BaseTailEstimator, DensityMixin, BaseEstimator):
    """Restricted GEV fit of block maxima and an upper confidence bound on the endpoint.

    Fits a generalised extreme value law with shape ``xi`` in ``[-1, 0]`` (Coles sign
    convention: ``xi < 0`` has a finite right endpoint) to independent block maxima,
    tests the fit with a parametric-bootstrap goodness-of-fit test, and bounds the
    right endpoint of the sampled law from above at a given confidence.

    Parameters
    ----------
    confidence : float, default=0.99
        One-sided confidence level of the upper bound, in ``(0, 1)``.
    method : {"combined", "profile", "order_statistic", "bootstrap"}, \
            default="combined"
        How ``upper_bound_`` is computed: ``"profile"`` likelihood of the endpoint
        (under-covers: 0.93-0.98 at a nominal 0.99 for ``xi`` in {-0.7, -1}, below
        0.9 at a nominal 0.9 for ``xi >= -1``; see
        :func:`~roacert.tail.profile_endpoint_bound`; not for certificates),
        ``"order_statistic"`` bound from the ``k`` largest maxima, ``"combined"``:
        with a structural tail exponent (from ``dimension`` or ``tail_exponent``)
        the order-statistic bound with that exponent, which needs no GEV fit and
        accepts atoms (the profile bound is still computed and reported in
        ``bound_profile_``; counting it only while it is finite would make the bound
        non-monotone in ``confidence``); without one, the larger of the
        order-statistic bound with the plug-in exponent and the profile bound,
        both resting on the GEV fit, so a rejected goodness of fit gives ``inf``.
        ``"bootstrap"`` is the paper's non-parametric percentile bootstrap, **kept
        only to reproduce the paper: it under-covers** (Bickel and Freedman 1981;
        0.82 for a nominal 0.99 at ``xi = -0.7``, ``n = 50``).
    gof : {"ad", "cvm", "ks"}, default="ad"
        Goodness-of-fit statistic: Anderson-Darling, Cramer-von Mises or
        Kolmogorov-Smirnov, calibrated by a parametric bootstrap. Anderson-Darling
        is the default because it was the most powerful measured: at n = 100 and
        the 5% level (``python -m benchmarks coverage --quick --only gof
        --reps 120``) mean power over five alternatives (two-population mixture, rare
        higher basin, dithered basins, Frechet ``xi = 0.2``, Weibull ``xi = -1.3``)
        was 0.75 (AD), 0.72 (CvM), 0.68 (KS), with size 0.01-0.09 for all three
        under GEV and Gumbel data (``benchmarks/results/coverage_gof.log``).
    gof_level : float, default=0.05
        ``gof_passed_`` is ``gof_pvalue_ >= gof_level``.
    n_gof_bootstrap : int, default=199
        Simulated refits calibrating the goodness-of-fit p-value.
    n_bootstrap : int, default=1000
        Resamples of ``method="bootstrap"``.
    k_order : int, default=None
        Number of top maxima of the order-statistic bound; default
        ``min(10, max(2, n // 10))``.
    tail_exponent : float, default=None
        Tail exponent ``a`` (``P(Y > y* - eps) ~ eps^a``) of the order-statistic
        bound. When ``None``, ``fit(..., dimension=d)`` uses the conservative
        ``a = (d + 1) / 2``, and without ``dimension`` the plug-in ``-1 / xi_hat``.
    pot : bool, default=False
        Also compute the peaks-over-threshold cross-check
        (:func:`roacert.tail.gpd_endpoint_bound`) on the raw values: every entry of a
        2-D ``X`` (all chain results), or the given values for a 1-D ``X``. It is
        reported in ``bound_pot_`` and ``shape_pot_`` and never enters
        ``upper_bound_``.
    random_state : int, RandomState instance or None, default=None
        Seeds the goodness-of-fit simulations and the bootstrap.

    Attributes
    ----------
    shape_ : float
        Fitted shape ``xi`` (Coles sign convention), in ``[-1, 0]``.
    loc_ : float
        Fitted location ``mu``.
    scale_ : float
        Fitted scale ``sigma``.
    endpoint_ : float
        Point estimate of the right endpoint ``mu - sigma / xi`` (``inf`` if Gumbel).
    upper_bound_ : float
        Upper confidence bound on the endpoint by ``method``; may be ``inf``.
    bound_method_ : {"profile", "order_statistic", "bootstrap"} or None
        The bound that gave ``upper_bound_``.
    relies_on_gev_ : bool
        Whether ``upper_bound_`` rests on the fitted GEV (the profile and bootstrap
        bounds, or the order-statistic bound with a plug-in tail exponent): a user
        should then also require ``gof_passed_``. The order-statistic bound with a
        structural tail exponent does not rest on the GEV fit.
    bound_profile_ : float
        Profile-likelihood bound (always computed).
    bound_order_statistic_ : float
        Order-statistic bound (always computed).
    tail_exponent_ : float
        Tail exponent used by the order-statistic bound.
    bound_pot_ : float
        Peaks-over-threshold bound on the raw values (``pot=True``), else ``nan``.
    shape_pot_ : float
        Shape ``xi`` of the restricted GPD fit of the raw values' excesses
        (``pot=True`` and a fit exists), else ``nan``; comparable with ``shape_``.
    gof_statistic_ : float
        Observed goodness-of-fit statistic.
    gof_pvalue_ : float
        Its parametric-bootstrap p-value. Its ``n_gof_bootstrap`` refits run in
        :meth:`fit` when the bound rests on the GEV fit, and on first access
        otherwise (the structural order-statistic bound, the certifier's default):
        the same seed, the same value.
    gof_passed_ : bool
        ``gof_pvalue_ >= gof_level`` (computed with it).
    converged_ : bool
        Whether the maximum likelihood fit met its gradient tolerances.
    at_boundary_ : {None, "xi=-1", "xi=0"}
        Boundary of the restricted shape range holding the fit, if any.
    infinite_reason_ : str or None
        Why ``upper_bound_`` is infinite; ``None`` when it is finite.
    atoms_ : str or None
        When the maxima have atoms (ties at the top, fewer than 10 distinct values,
        zero spread) and a structural exponent allowed the order-statistic bound
        anyway, the sentence describing the atoms; else ``None``.
    n_samples_ : int
        Number of block maxima.
    loglik_ : float
        Maximised log-likelihood.
    n_features_in_ : int
        Number of columns of ``X`` in :meth:`fit` (the block size of a 2-D ``X``;
        1 for maxima given directly).

    See Also
    --------
    BlockMaxima : Builds the block maxima from independent per-chain results.
    roacert.tail.profile_endpoint_bound : The profile bound as a function.
    roacert.tail.order_statistic_bound : The order-statistic bound as a function.

    Notes
    -----
    Assumed: the block maxima are independent (each chain contributes one value; see
    :class:`BlockMaxima`) and identically distributed, approximately GEV with
    ``xi <= 0``; the goodness-of-fit test is evidence for the GEV part, not proof.
    Proved by construction: ``upper_bound_`` is never below the sample maximum (but
    for ``method="bootstrap"``, whose bound can fall below it at low confidence: the
    certifier then leaves the level inconclusive, its bound below a value seen), the
    profile bound is never below ``endpoint_``, non-finite input and fewer than 10
    maxima never give a finite bound, and atoms (zero spread, a tied maximum, fewer
    than 10 distinct values) give a finite bound only through the order-statistic
    bound with a structural exponent: an atom at the top of the law is a tail
    exponent 0, below any ``a``, so that bound stays conservative (a monitored
    quantity that is constant on the set, such as ``Vdot / V = -2`` for
    ``f(x) = -x`` and ``V = |x|^2``, gives exactly tied maxima). Not proved: the nominal
    coverage. The profile bound's chi-square calibration is asymptotic and the MLE is
    non-regular for ``xi <= -1/2``; the order-statistic bound is asymptotic in
    ``n`` and conservative only when ``a`` is an upper bound on the true tail
    exponent (``a = (d + 1) / 2`` for a non-degenerate maximum on the boundary of a
    ``d``-dimensional searched set, paper Section 3, Theorem 1; flat directions only
    lower the true exponent, but a non-smooth ``f`` or ``V``, e.g. a ReLU network,
    can have kinks where the value drops linearly, up to ``a = d``: pass
    ``tail_exponent=d`` there); the measured coverages are in
    ``docs/certificate.rst`` and ``benchmarks/results/coverage_*.log``. Above all,
    the bound concerns the *sampled* law: a region where the true maximum lies
    that no chain visits is invisible to the fit and to the test ("an estimate of
    a bound is not a bound", Goodfellow 2018).

    The estimator passes scikit-learn's ``check_estimator`` except
    ``check_fit1d``: a 1-D array of block maxima is accepted by design (as
    :class:`~sklearn.isotonic.IsotonicRegression` takes one), so pass
    ``expected_failed_checks={"check_fit1d": "1-D input accepted"}``.

    References
    ----------
    Coles, S. (2001). An Introduction to Statistical Modeling of Extreme Values.
    Smith, R. L. (1985). Maximum likelihood estimation in a class of nonregular
    cases. Biometrika 72.
    de Haan, L. (1981). Estimation of the minimum of a function using order
    statistics. JASA 76.
    Bickel, P. J. and Freedman, D. A. (1981). Some asymptotic theory for the
    bootstrap. Ann. Statist. 9.

    Examples
    --------
    >>> from roacert.tail import GEVTailEstimator
    >>> from roacert.tail._gev import gev_rvs
    >>> x = gev_rvs(-0.5, 0.0, 1.0, size=200, random_state=0)
    >>> est = GEVTailEstimator(confidence=0.99, random_state=0).fit(x)
    >>> bool(est.upper_bound_ >= est.endpoint_ >= x.max())
    True
    """

    _parameter_constraints = {
        "confidence": [Interval(Real, 0, 1, closed="neither")],
        "method": [StrOptions({"combined", "profile", "order_statistic", "bootstrap"})],
        "gof": [StrOptions({"cvm", "ks", "ad"})],
        "gof_level": [Interval(Real, 0, 1, closed="neither")],
        "n_gof_bootstrap": [Interval(Integral, 1, None, closed="left")],
        "n_bootstrap": [Interval(Integral, 1, None, closed="left")],
        "k_order": [Interval(Integral, 2, None, closed="left"), None],
        "tail_exponent": [Interval(Real, 0, None, closed="neither"), None],
        "pot": ["boolean"],
        "random_state": ["random_state"],
    }

    def __init__(
        self,
        *,
        confidence=0.99,
        method="combined",
        gof="ad",
        gof_level=0.05,
        n_gof_bootstrap=199,
        n_bootstrap=1000,
        k_order=None,
        tail_exponent=None,
        pot=False,
        random_state=None,
    ):
        self.confidence = confidence
        self.method = method
        self.gof = gof
        self.gof_level = gof_level
        self.n_gof_bootstrap = n_gof_bootstrap
        self.n_bootstrap = n_bootstrap
        self.k_order = k_order
        self.tail_exponent = tail_exponent
        self.pot = pot
        self.random_state = random_state

    def _check_X(self, X, reset, raw=False):
        """Validate ``X`` and return the block maxima (row maxima of a 2-D ``X``)."""
        if np.ndim(X) == 1:
            X = check_array(X, ensure_2d=False, dtype=np.float64,
                            input_name="X").reshape(-1, 1)
        X = validate_data(self, X, reset=reset, dtype=np.float64)
        if raw:
            return X.max(axis=1), X.ravel()
        return X.max(axis=1)

    @_fit_context(prefer_skip_nested_validation=True)
    def fit(self, X, y=None, dimension=None):
        """Fit the GEV, test the fit and bound the right endpoint.

        Parameters
        ----------
        X : array-like of shape (n_blocks,) or (n_blocks, block_size)
            Independent block maxima, or one row of independent chain results per
            block: the block maximum is then the row maximum (a single column is
            the maxima themselves).
        y : None
            Ignored.
        dimension : int, default=None
            Dimension of the searched set; when ``tail_exponent`` is ``None`` it sets
            the order-statistic tail exponent to ``(dimension + 1) / 2``.

        Returns
        -------
        self : GEVTailEstimator
        """
        x, raw = self._check_X(X, reset=True, raw=True)
        if dimension is not None and not (
            isinstance(dimension, Integral) and not isinstance(dimension, bool)
            and dimension >= 1
        ):
            raise ValueError(f"dimension must be a positive integer, got {dimension!r}.")
        rng = check_random_state(self.random_state)
        # Child seeds drawn up front, so results do not depend on what is computed.
        seed_gof, seed_boot = rng.randint(np.iinfo(np.int32).max, size=2)

        n = x.size
        self.n_samples_ = n
        self.bound_pot_ = self.shape_pot_ = math.nan
        if self.pot:
            b_pot = gpd_endpoint_bound(raw, self.confidence)
            self.bound_pot_ = float(b_pot.value)
            top = np.sort(raw)[::-1][:b_pot.k + 1] if b_pot.k is not None else None
            if top is not None and _degenerate_reason(top) is None:
                self.shape_pot_ = float(gpd_fit(raw, b_pot.k).shape)
        reason = _degenerate_reason(x)
        fit = None
        if n >= 2 and np.ptp(x) > 0:
            fit = gev_fit(x)
        if fit is None:
            self.shape_ = self.loc_ = self.scale_ = self.endpoint_ = math.nan
            self.loglik_ = math.nan
            self.converged_ = False
            self.at_boundary_ = None
        else:
            self.shape_ = fit.shape
            self.loc_ = fit.loc
            self.scale_ = fit.scale
            self.endpoint_ = fit.endpoint
            self.loglik_ = fit.loglik
            self.converged_ = fit.converged
            self.at_boundary_ = fit.at_boundary

        if self.tail_exponent is not None:
            a = float(self.tail_exponent)
        elif dimension is not None:
            a = (dimension + 1) / 2.0
        elif fit is not None:
            a = math.inf if fit.shape >= 0 else -1.0 / fit.shape
        else:
            a = math.inf
        self.tail_exponent_ = a

        structural = self.tail_exponent is not None or dimension is not None
        k = default_k(n) if self.k_order is None else self.k_order
        self.atoms_ = None
        if reason is not None:
            self.bound_profile_ = self.bound_order_statistic_ = math.inf
            self.upper_bound_ = math.inf
            self.infinite_reason_ = reason
            self.gof_statistic_ = math.nan
            self._gof_pvalue, self._gof_args = math.nan, None
            self.bound_method_ = None
            self.relies_on_gev_ = False
            if (structural and self.method in ("combined", "order_statistic")
                    and _hard_degenerate_reason(x) is None and k <= n):
                # Atoms (ties, few distinct values: e.g. a monitored quantity that is
                # constant on the set) rule out a GEV, not the order-statistic bound:
                # an atom at the top is a tail exponent 0 < a, so the structural
                # bound stays conservative.
                b_ord = order_statistic_bound(x, self.confidence, k=k, tail_exponent=a,
                                              allow_atoms=True)
                self.bound_order_statistic_ = b_ord.value
                self.upper_bound_ = float(b_ord.value)
                self.bound_method_ = "order_statistic"
                self.atoms_ = reason
                self.infinite_reason_ = None if math.isfinite(b_ord.value) else reason
            return self

        if k > n:
            raise ValueError(f"k_order={k} exceeds the number of block maxima n={n}.")
        if not fit.converged:
            reason_fit = "the maximum likelihood fit did not converge"
        else:
            reason_fit = None
        self.gof_statistic_ = gof_statistic(x, fit, self.gof)
        # the p-value's refits run now only when the bound rests on the GEV fit, else
        # on first access of gof_pvalue_ (from the same seed: the same value)
        self._gof_pvalue = None
        self._gof_args = (x, fit, self.gof, self.n_gof_bootstrap, self.gof_level, seed_gof)
        if not (structural and self.method in ("combined", "order_statistic")):
            self._gof_test()

        b_prof = profile_endpoint_bound(x, self.confidence)
        b_ord = order_statistic_bound(x, self.confidence, k=k, tail_exponent=a)
        self.bound_profile_ = b_prof.value
        self.bound_order_statistic_ = b_ord.value
        reasons = []
        if self.method == "profile":
            bounds = [b_prof]
        elif self.method == "order_statistic":
            bounds = [b_ord]
        elif self.method == "combined":
            bounds = [b_ord]
            if structural:
                # The structural exponent (a smooth function on a compact set,
                # xi = -1/a) carries the bound alone: it needs no GEV fit, and a
                # profile bound that counts only while finite would make the bound
                # non-monotone in the confidence (finite at 0.8, infinite at 0.9).
                # The profile bound stays reported in ``bound_profile_``.
                pass
            elif not self.gof_passed_:
                # The GEV model is rejected: its profile bound means nothing, and a
                # plug-in tail exponent taken from it neither.
                reasons.append(
                    "goodness of fit rejected the GEV model (p = "
                    f"{self.gof_pvalue_:.3g}) and no structural tail exponent "
                    "(dimension or tail_exponent) was given")
                bounds = []
            else:
                bounds.append(b_prof)
        else:
            bounds = [percentile_bootstrap_bound(x, self.confidence, self.n_bootstrap,
                                                 random_state=seed_boot)]
        if bounds:
            best = max(bounds, key=lambda b: b.value)
            self.upper_bound_ = float(best.value)
            self.bound_method_ = best.method
        else:
            self.upper_bound_ = math.inf
            self.bound_method_ = None
        reasons += [f"{b.method} bound: {b.reason}" for b in bounds if b.reason is not None]
        self.relies_on_gev_ = self.bound_method_ in ("profile", "bootstrap") or (
            self.bound_method_ == "order_statistic" and not structural)
        if reason_fit is not None and self.relies_on_gev_:
            # A bound from an unconverged fit is not trusted.
            self.upper_bound_ = math.inf
            reasons.insert(0, reason_fit)
        self.infinite_reason_ = "; ".join(reasons) if math.isinf(self.upper_bound_) else None
        return self

    def _gof_test(self):
        """The goodness-of-fit p-value, computed on the first call after ``fit``."""
        if "_gof_pvalue" not in vars(self):
            raise AttributeError("the goodness of fit is known only after fit")
        if self._gof_pvalue is None:
            x, fit, statistic, n_boot, _, seed = self._gof_args
            self._gof_pvalue = gof_pvalue(x, fit, statistic=statistic, n_boot=n_boot,
                                          random_state=seed).pvalue
        return self._gof_pvalue

    def _deferred(self):
        # the report leaves a p-value not yet computed at NaN rather than compute it
        return ("gof_pvalue", "gof_passed") if self._gof_pvalue is None else ()

    @property
    def gof_pvalue_(self):
        """float: The parametric-bootstrap p-value of ``gof_statistic_``.

        Computed in ``fit`` when the bound rests on the GEV fit, else on first access.
        """
        return self._gof_test()

    @property
    def gof_passed_(self):
        """bool: ``gof_pvalue_ >= gof_level`` (``False`` without a GEV fit)."""
        pvalue = self._gof_test()
        return bool(pvalue >= self._gof_args[4]) if self._gof_args is not None else False

    def score_samples(self, X):
        """GEV log-density of each sample under the fitted law.

        Parameters
        ----------
        X : array-like of shape (n_samples,) or (n_samples, block_size)
            Maxima, or blocks whose row maxima are scored (as in :meth:`fit`).

        Returns
        -------
        log_density : ndarray of shape (n_samples,)
            ``-inf`` outside the support; ``nan`` if no law could be fitted.
        """
        check_is_fitted(self)
        x = self._check_X(X, reset=False)
        return np.asarray(gev_logpdf(x, self.shape_, self.loc_, self.scale_), dtype=float)

    def score(self, X, y=None):
        """Mean log-likelihood of ``X`` under the fitted law (higher is better).

        Parameters
        ----------
        X : array-like of shape (n_samples,) or (n_samples, block_size)
        y : None
            Ignored.

        Returns
        -------
        score : float
        """
        return float(np.mean(self.score_samples(X)))
