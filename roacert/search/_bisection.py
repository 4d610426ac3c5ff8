"""Bisection on the level ``rho`` with counterexample-driven early rejection."""

from __future__ import annotations

from numbers import Integral, Real

from sklearn.base import BaseEstimator
from sklearn.utils._param_validation import Interval

__all__ = ["BisectionSearch"]


class BisectionSearch(BaseEstimator):
    """Find the largest certified level by bracketing and bisection.

    The search only sees the answer of ``certify(rho)`` for each level it asks
    about; what a certificate means is decided elsewhere. It relies on
    monotonicity: if ``rho`` is certified, every smaller level is. That holds for
    the default ``region="sublevel"`` formulation (the monitored supremum grows
    with ``rho``), not for the paper's boundary formulation.

    Parameters
    ----------
    rho_low : float or None, default=None
        A level believed safe. It is tested too; when it is not certified it is
        divided by ``shrink`` until a level is. ``None`` starts from
        ``initial_level``.
    rho_high : float or None, default=None
        An upper end of the bracket. ``None`` finds one by multiplying the
        certified level by ``growth`` until a level is not certified. When the
        first level fails, the last level that failed is the upper end (with or
        without ``rho_high``).
    initial_level : float, default=1.0
        First level tried when ``rho_low`` is None. Near the origin every
        candidate whose linearization decreases is certified, so shrinking from
        any start reaches a certified level.
    rtol : float, default=0.01
        Stop when ``(hi - lo) <= rtol * lo``.
    max_iter : int, default=30
        Largest number of bisection steps.
    growth : float, default=2.0
        Factor of the upward bracketing.
    shrink : float, default=10.0
        Factor of the downward search for a first certified level.
    max_expansions : int, default=30
        Largest number of upward bracketing steps (multiplications by ``growth``)
        or downward ones (divisions by ``shrink``, after the first level).

    Attributes
    ----------
    stopped_reason_ : str
        How the last :meth:`run` ended: ``"converged"`` (the bracket is within
        ``rtol``), or a sentence when it ended otherwise: ``rho_high`` certified
        (the largest certified level may be larger), the upward growth spent
        without a failing level, the downward search spent without a certified
        one, or ``max_iter`` bisection steps spent.
    """

    _parameter_constraints = {
        "rho_low": [Interval(Real, 0, None, closed="neither"), None],
        "rho_high": [Interval(Real, 0, None, closed="neither"), None],
        "initial_level": [Interval(Real, 0, None, closed="neither")],
        "rtol": [Interval(Real, 0, None, closed="neither")],
        "max_iter": [Interval(Integral, 0, None, closed="left")],
        "growth": [Interval(Real, 1, None, closed="neither")],
        "shrink": [Interval(Real, 1, None, closed="neither")],
        "max_expansions": [Interval(Integral, 1, None, closed="left")],
    }

    def __init__(self, *, rho_low=None, rho_high=None, initial_level=1.0, rtol=0.01,
                 max_iter=30, growth=2.0, shrink=10.0, max_expansions=30):
        self.rho_low = rho_low
        self.rho_high = rho_high
        self.initial_level = initial_level
        self.rtol = rtol
        self.max_iter = max_iter
        self.growth = growth
        self.shrink = shrink
        self.max_expansions = max_expansions

    def __sklearn_tags__(self):
        tags = super().__sklearn_tags__()
        tags.requires_fit = False  # a parameter container: run() does the work
        return tags

    def run(self, certify):
        """Search with ``certify(rho, stage) -> bool`` (True when certified).

        Parameters
        ----------
        certify : callable
            Called with a level and a stage label (``"lower"``, ``"upper"``,
            ``"bisection"``); returns whether the level was certified.

        Returns
        -------
        rho : float
            Largest certified level found (0.0 when none was).

        Notes
        -----
        No level is asked about twice. When the first level fails, the search
        shrinks it until a level is certified and bisects between that level and
        the last one that failed; it asks about ``rho_high`` (or grows upward) only
        when the first level is certified.
        """
        self._validate_params()
        if self.rho_low is not None and self.rho_high is not None and \
                self.rho_low >= self.rho_high:
            raise ValueError(
                f"rho_low = {self.rho_low} must be smaller than rho_high = {self.rho_high}"
            )
        lo = self.initial_level if self.rho_low is None else self.rho_low
        if self.rho_low is None and self.rho_high is not None:
            # the default start below the given upper end (a given rho_low is tested
            # as it is: it is already below rho_high)
            lo = min(lo, self.rho_high / self.growth)
        self.stopped_reason_ = "converged"
        failed = None
        # the first level, then up to max_expansions divisions
        for _ in range(self.max_expansions + 1):
            if certify(lo, "lower"):
                break
            failed = lo
            lo /= self.shrink
        else:
            self.stopped_reason_ = (
                f"no level was certified down to {failed:.3g} (max_expansions="
                f"{self.max_expansions} divisions by shrink={self.shrink:g})")
            return 0.0

        if failed is not None:
            # the last level that failed on the way down bounds the bracket (below any
            # rho_high): growing from lo again would retry levels known to fail
            hi = failed
        elif self.rho_high is not None:
            hi = self.rho_high
            if certify(hi, "upper"):
                self.stopped_reason_ = (
                    f"rho_high={hi:.6g} is certified: the largest certified level may be "
                    "larger")
                return hi
        else:
            hi = lo * self.growth
            for _ in range(self.max_expansions):
                if not certify(hi, "upper"):
                    break
                lo, hi = hi, hi * self.growth
            else:
                self.stopped_reason_ = (
                    f"every level up to {lo:.6g} is certified (max_expansions="
                    f"{self.max_expansions} multiplications by growth={self.growth:g}): the "
                    "largest certified level may be larger")
                return lo

        for _ in range(self.max_iter):
            if hi - lo <= self.rtol * lo:
                break
            mid = 0.5 * (lo + hi)
            if not lo < mid < hi:  # adjacent floats: no new level between them
                self.stopped_reason_ = (
                    f"the bracket [{lo!r}, {hi!r}] reached floating-point resolution "
                    f"before rtol={self.rtol:g}")
                return lo
            if certify(mid, "bisection"):
                lo = mid
            else:
                hi = mid
        else:
            if hi - lo > self.rtol * lo:
                self.stopped_reason_ = (
                    f"max_iter={self.max_iter} bisection steps spent: the bracket "
                    f"[{lo:.6g}, {hi:.6g}] is wider than rtol={self.rtol:g}")
        return lo
