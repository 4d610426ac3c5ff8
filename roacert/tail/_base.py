"""The contract between a tail estimator and the certifier's decision rule."""

from __future__ import annotations

import math
from dataclasses import dataclass

__all__ = ["BaseTailEstimator", "TailReport"]


@dataclass(frozen=True)
class TailReport:
    """What the decision rule reads of a fitted tail estimator.

    Built by :meth:`BaseTailEstimator.tail_report`, or by :meth:`of` from any
    estimator that follows the protocol without inheriting the base class.
    The diagnostics default to NaN (numbers) and None (the rest).
    """

    upper_bound: float
    relies_on_gev: bool
    converged: bool = True
    gof_passed: bool = True
    shape: float = math.nan
    loc: float = math.nan
    scale: float = math.nan
    endpoint: float = math.nan
    bound_profile: float = math.nan
    bound_order_statistic: float = math.nan
    gof_pvalue: float = math.nan
    at_boundary: object = None
    infinite_reason: str | None = None
    bound_method: str | None = None
    atoms: object = None

    @classmethod
    def of(cls, estimator):
        """The report of a fitted tail estimator, whether or not it inherits the base.

        An estimator that does not inherit :class:`BaseTailEstimator` is read by
        the same protocol (its fitted attributes and their defaults).

        Parameters
        ----------
        estimator : fitted tail estimator

        Returns
        -------
        report : TailReport
        """
        if isinstance(estimator, BaseTailEstimator):
            return estimator.tail_report()
        return BaseTailEstimator.tail_report(estimator)


_NUMBERS = ("shape", "loc", "scale", "endpoint", "bound_profile", "bound_order_statistic",
            "gof_pvalue")
_OTHERS = ("at_boundary", "infinite_reason", "bound_method", "atoms")


class BaseTailEstimator:
    """Mixin for tail estimators: what :class:`~roacert.ROACertifier` reads of a fit.

    A tail estimator has ``confidence`` and ``random_state`` parameters (the
    certifier sets both at every level) and a ``fit(maxima, dimension=...)``
    method (``dimension``: that of the searched set) that sets

    - ``upper_bound_`` (required): upper confidence bound of the right endpoint
      of the maxima's law; a level is certified only when it is negative;
    - ``relies_on_gev_``: whether the bound rests on a fitted GEV model. When
      ``fit`` does not set it, it is True when ``fit`` sets ``gof_passed_`` or
      ``converged_``. When True, ``fit`` must set ``converged_`` and
      ``gof_passed_``: a level is certified only when both are true;
    - optional diagnostics, reported in each level's ``tail`` (NaN, or None,
      when not set): ``shape_``, ``loc_``, ``scale_``, ``endpoint_``,
      ``bound_profile_``, ``bound_order_statistic_``, ``gof_pvalue_``,
      ``at_boundary_``, ``infinite_reason_`` (why the bound is infinite),
      ``bound_method_`` and ``atoms_`` (why tied maxima were accepted). A
      diagnostic the bound does not rest on may be computed on first access
      (:class:`~roacert.tail.GEVTailEstimator`'s ``gof_pvalue_`` under a structural
      tail exponent); the report then holds its default.

    An estimator that follows this protocol without inheriting the mixin works
    too (:meth:`TailReport.of` reads it the same way).
    """

    def _deferred(self):
        """Names of the diagnostics computed on first access and not computed yet."""
        return ()

    def tail_report(self):
        """The fitted bound, the GEV checks and the diagnostics, with their defaults.

        Returns
        -------
        report : TailReport

        Raises
        ------
        TypeError
            When ``fit`` set no ``upper_bound_``, or relies on a GEV model and set
            no ``converged_`` or ``gof_passed_``.
        """
        name = type(self).__name__
        if not hasattr(self, "upper_bound_"):
            raise TypeError(f"tail_estimator {name} set no upper_bound_ in fit")
        # diagnostics the estimator computes on first access, not yet computed: the
        # report leaves them at their defaults (an estimator defers only those its
        # bound does not rest on)
        deferred = self._deferred() if isinstance(self, BaseTailEstimator) else ()

        def has(attr):
            return attr in deferred or hasattr(self, attr + "_")

        relies_on_gev = (bool(self.relies_on_gev_) if hasattr(self, "relies_on_gev_")
                         else has("gof_passed") or has("converged"))
        missing = [a + "_" for a in ("converged", "gof_passed") if not has(a)]
        if relies_on_gev and missing:
            raise TypeError(
                f"tail_estimator {name} relies on a GEV model but set no "
                f"{' or '.join(missing)} in fit: the certifier cannot check its fit")

        def number(attr):
            value = None if attr in deferred else getattr(self, attr + "_", None)
            return math.nan if value is None else float(value)

        return TailReport(
            upper_bound=float(self.upper_bound_), relies_on_gev=relies_on_gev,
            converged=bool(getattr(self, "converged_", True)),
            gof_passed=("gof_passed" in deferred
                        or bool(getattr(self, "gof_passed_", True))),
            **{attr: number(attr) for attr in _NUMBERS},
            **{attr: getattr(self, attr + "_", None) for attr in _OTHERS})
