"""The outcome of one level's test: :class:`LevelResult` and its statuses."""

from __future__ import annotations

from dataclasses import dataclass, field
from numbers import Integral, Real

import numpy as np

__all__ = ["LevelResult", "STATUSES"]

STATUSES = ("certified", "rejected", "inconclusive")

_TAIL_COLUMNS = ("shape", "loc", "scale", "endpoint", "bound_profile",
                 "bound_order_statistic", "gof_pvalue", "n_blocks")
_EVIDENCE_COLUMNS = ("n_chains", "n_distinct_maxima", "top_hits", "unseen_mass",
                     "xi_theory", "warning")


def _is_scalar(value):
    return value is None or isinstance(value, (bool, str, Integral, Real, np.generic))


@dataclass
class LevelResult:
    """Outcome of the certification of one level.

    Attributes
    ----------
    rho : float
        The level.
    status : {"certified", "rejected", "inconclusive"}
        ``"rejected"`` means a counterexample was found (exact evidence);
        ``"inconclusive"`` means no counterexample was seen but the statistical
        bound does not certify (``reason`` says why); ``"certified"`` means the
        upper confidence bound of the monitored supremum is negative (when the bound
        rests on the GEV fit, i.e. a tail estimator without a structural exponent,
        the fit must also have converged and passed its goodness-of-fit test; the
        default order-statistic bound uses no fit, and its goodness of fit is a
        reported diagnostic).
    reason : str
        Why the status was reached, in words.
    upper_bound : float
        Upper confidence bound of the monitored quantity (``inf`` when the tail
        cannot exclude an unbounded endpoint; ``nan`` after a counterexample).
    max_observed : float
        Largest monitored value any chain evaluated.
    counterexample : ndarray of shape (dim,) or None
        A state with ``0 < V(x) <= rho`` and ``Vdot(x) >= 0`` (rechecked in float64).
    confidence : float
    region : str
        ``"sublevel"`` (monitored ``Vdot / V`` on ``{0 < V <= rho}``) or
        ``"boundary"`` (monitored ``Vdot`` on ``{V = rho}``).
    tail : dict
        Fitted tail statistics (shape, loc, scale, endpoint, bounds, goodness of fit).
    evidence : dict
        Sampler-coverage evidence (chains, distinct maxima, unseen-mass estimate).
    seed : int
        Seed of this level's sampler and tail estimator.
    stage : str
        Where in the search the level was tried.
    time_s : float
        Wall time of this level.
    maxima : ndarray of shape (n_blocks,) or None
        The block maxima the tail estimator was fitted to (``None`` after a
        counterexample). To look at them as the certifier did, pass an estimator
        fitted with the searched set's dimension (the state dimension ``d`` for
        ``region="sublevel"``, ``d - 1`` on the boundary) and the confidence of the
        look that decided: ``conf = res.tail.get("look_confidence",
        res.tail["test_confidence"])``, ``est = GEVTailEstimator(confidence=conf
        ).fit(res.maxima, dimension=d)``, then
        ``roacert.plotting.plot_tail_diagnostics(res.maxima, est)``; without an
        estimator the panels show a GEV-only fit, whose bound is not the
        certificate's.
    """

    rho: float
    status: str
    reason: str
    upper_bound: float
    max_observed: float
    counterexample: np.ndarray | None
    confidence: float
    region: str
    tail: dict = field(default_factory=dict)
    evidence: dict = field(default_factory=dict)
    seed: int = 0
    stage: str = "single"
    time_s: float = 0.0
    maxima: np.ndarray | None = None

    @property
    def certified(self):
        """True when the status is ``"certified"``."""
        return self.status == "certified"

    @property
    def upper_bound_chains(self):
        """The chains' own bound, before the floor at the limit at the origin.

        ``upper_bound`` is raised to ``core_rate`` where this lies below it (a
        lower bound of the supremum, exact at the origin): judge the statistics
        by this one. ``upper_bound`` when the level has no tail fit (rejected).
        """
        return float(self.tail.get("upper_bound_chains", self.upper_bound))

    def to_record(self):
        """Flat dict for one row of :attr:`ROACertifier.history_`.

        Holds the level, status, reason, bound, the largest observed value, and
        every scalar entry of ``tail`` and ``evidence`` (evidence keys that clash
        with tail keys get an ``evidence_`` prefix).

        Returns
        -------
        row : dict of str to scalar
        """
        row = {
            "rho": self.rho, "stage": self.stage, "status": self.status,
            "reason": self.reason, "upper_bound": self.upper_bound,
            "max_observed": self.max_observed, "confidence": self.confidence,
            "has_counterexample": self.counterexample is not None,
        }
        for key in _TAIL_COLUMNS:
            row[key] = self.tail.get(key, np.nan)
        for key, value in self.tail.items():
            if key not in row and _is_scalar(value):
                row[key] = value
        for key in _EVIDENCE_COLUMNS:
            row[key] = self.evidence.get(key, np.nan)
        for key, value in self.evidence.items():
            if key not in _EVIDENCE_COLUMNS and _is_scalar(value):
                row[key if key not in row else f"evidence_{key}"] = value
        row["seed"] = self.seed
        row["time_s"] = self.time_s
        return row

    def to_dict(self):
        """All fields as JSON-serialisable Python values.

        Returns
        -------
        record : dict
            Every field of the dataclass; arrays become lists, NumPy scalars
            Python numbers.
        """
        from roacert._record import to_jsonable

        out = {name: getattr(self, name) for name in self.__dataclass_fields__}
        return to_jsonable(out)
