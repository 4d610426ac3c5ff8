"""The certifier: composes sampler, block maxima, tail estimator and search.

It owns no mathematics: geometry is in :mod:`roacert._region`, exploration in
:mod:`roacert.sampling`, statistics in :mod:`roacert.tail`, the level search in
:mod:`roacert.search`.
"""

from __future__ import annotations

import functools
import time
import warnings
from dataclasses import dataclass, field
from numbers import Integral, Real

import numpy as np
import pandas as pd
import torch
from sklearn.base import BaseEstimator, clone
from sklearn.utils import check_random_state
from sklearn.utils._param_validation import HasMethods, Interval, StrOptions
from sklearn.utils.validation import check_is_fitted

from roacert._region import (
    REGION_KINDS,
    Region,
    _hessian_at_origin,
    linearization_directions,
    preconditioner,
    resolve_dtype,
)
from roacert.exceptions import (
    NonFiniteValueError,
    NotAnEquilibriumError,
    NotPositiveDefiniteError,
    RoacertError,
    SystemShapeError,
    UnboundedLevelSetError,
)
from roacert.sampling import LangevinSampler
from roacert.sampling._evidence import coverage_evidence
from roacert.sampling._langevin import merge_samples
from roacert.search import BisectionSearch
from roacert.systems._checks import (
    EQUILIBRIUM_ATOL,
    _definite_with_margin,
    check_hurwitz,
    jacobian_at_origin,
    lyapunov_proves_hurwitz,
)
from roacert.tail import BlockMaxima, GEVTailEstimator
from roacert.tail._bounds import MIN_BLOCK_MAXIMA

__all__ = ["ROACertifier", "LevelResult", "STATUSES"]

STATUSES = ("certified", "rejected", "inconclusive")

# "auto" looks: two looks from this dimension up (below it a step costs about the
# same for a quarter of the chains as for all of them, so a first look saves nothing)
_AUTO_LOOKS_MIN_DIM = 50
# relative gap under which a value observed above the bound is a rounding tie
_TIE_RTOL = 1e-12
# the fewest block maxima a look (other than the last) must give the tail fit
_MIN_LOOK_BLOCKS = 10

_TAIL_COLUMNS = ("shape", "loc", "scale", "endpoint", "bound_profile",
                 "bound_order_statistic", "gof_pvalue", "n_blocks")
_EVIDENCE_COLUMNS = ("n_chains", "n_distinct_maxima", "top_hits", "unseen_mass",
                     "xi_theory", "warning")


def _is_scalar(value):
    return value is None or isinstance(value, (bool, str, Integral, Real, np.generic))


class _TimeBudgetExceeded(Exception):
    """Raised inside the search when ``max_time`` is spent (never escapes ``fit``)."""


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


class ROACertifier(BaseEstimator):
    """Statistical certification of a region of attraction (SCORE, with sound defaults).

    ``ROACertifier(...).fit(system, V)`` finds the largest level ``rho`` such that
    the sublevel set ``{V <= rho}`` is certified to lie in the region of
    attraction of the origin, at the stated statistical confidence.

    Parameters
    ----------
    sampler : estimator or None, default=None
        Exploration step: an estimator (``get_params``/``set_params``, so that it
        can be cloned) with a ``random_state`` parameter and a ``sample(region)``
        method returning a :class:`~roacert.sampling.SampleResult`; an
        ``n_chains`` parameter enables ``looks``, a ``warm_start`` argument of
        ``sample`` enables ``warm_start``. ``None`` uses
        :class:`~roacert.LangevinSampler` with its defaults. Cloned into
        ``sampler_``.
    block_maxima : estimator or None, default=None
        Step with ``get_params`` and ``transform(values)``; ``None`` uses
        :class:`~roacert.BlockMaxima`. Cloned into ``block_maxima_``.
    tail_estimator : estimator or None, default=None
        Estimator with ``confidence`` and ``random_state`` parameters and
        ``fit(maxima, dimension=...)`` setting ``upper_bound_`` (the level is
        certified when it is negative). One that tests a GEV model sets
        ``relies_on_gev_ = True`` (or reports ``gof_passed_`` or ``converged_``)
        and must then set
        ``converged_`` and ``gof_passed_``, which the certifier checks;
        ``shape_``, ``loc_``, ``scale_``, ``endpoint_``, ``gof_pvalue_`` and the
        other diagnostics of :class:`~roacert.GEVTailEstimator` are reported when
        present (NaN otherwise). ``None`` uses :class:`~roacert.GEVTailEstimator`.
        Cloned into ``tail_estimator_``.
    search : estimator or None, default=None
        Step with ``get_params`` and ``run(certify)``; ``None`` uses
        :class:`~roacert.BisectionSearch`. Cloned into ``search_``.
    confidence : float or None, default=None
        Confidence of each level's upper bound. ``None`` keeps the tail
        estimator's own ``confidence`` (0.99 by default); a value here overrides it.
    region : {"sublevel", "boundary"}, default="sublevel"
        ``"sublevel"`` certifies ``Vdot < 0`` on the component of ``{0 < V <= rho}``
        around the origin that the chains search and :meth:`predict` accepts (its
        part star-shaped about the origin) by bounding the decay ratio ``Vdot / V``
        there (sound, and monotone in ``rho`` so bisection is sound).
        ``"boundary"`` is the paper's formulation (``Vdot`` on ``{V = rho}``), kept
        for reproduction: it is neither a proof
        of decrease inside the set nor monotone in ``rho``.
    confirm : bool, default=True
        Re-certify the level found by the search with fresh, independent chains
        and report that test. The level was chosen by looking at the data of the
        search; the confirmation tries at most 3 candidate levels from the top,
        each at confidence ``1 - (1 - confidence) / 3`` (Bonferroni), so the
        probability that it confirms a wrong level is at most ``1 - confidence``
        whatever the search saw. With ``confirm=False`` the level is the largest
        one the search certified: each level's test has error at most
        ``1 - confidence``, but the search tests several, so the chosen one's is
        not bounded by it.
    looks : int or "auto", default="auto"
        Sequential early stopping within a level. With ``looks = k > 1`` the
        sampler's chains run in ``k`` groups, each look holding four times the
        chains of the one before and the last all ``n_chains``; after each group
        the bound of all chains so far is computed at confidence
        ``1 - (1 - confidence) / k``, and the level stops at the first look that
        certifies it (or at a counterexample). By the union bound over the looks
        the level's probability of a false certificate stays at most
        ``1 - confidence``; the price is a slightly wider bound at each look. A
        level far from the boundary is then certified by a quarter of the chains.
        ``"auto"`` is 2 for ``dim >= 50`` and 1 (no split) below, where a step's
        cost hardly depends on the number of chains. Looks too small for 10 block
        maxima are dropped (and not counted in ``k``). Needs a sampler with an
        ``n_chains`` parameter (otherwise one look).
    warm_start : bool, default=False
        Start part of each search level's chains (the sampler's ``warm_share``)
        from the chain states of the level tried before it, scaled radially to the
        new level, with the sampler's shorter ``n_warm_steps`` Langevin phase.
        Given the previous level every chain still draws its start from one fixed
        mixture, so the chains of a level stay i.i.d.; the confirmation run always
        starts fresh. The shorter phase applies to all chains of a warm level, the
        fresh ones too. Warm chains are resampled, with replacement, from the
        previous level's best states, so several chains can start at the same
        place: a warm level's coverage evidence (``top_hits``, ``unseen_mass``)
        then looks better than the exploration was. Needs a sampler whose
        ``sample`` takes ``warm_start``.
    max_time : float or None, default=None
        Wall-time budget of :meth:`fit` in seconds. It is checked before each
        level after the first starts (a level in progress is finished); when it is spent the
        search stops and ``certified_rho_`` is the largest level certified so far
        (``stopped_reason_`` says so, and ``confirmed_`` is False when the
        confirmation run did not take place). ``None`` means no budget.
    random_state : int, RandomState instance or None, default=None
        Seeds every level (the sampler's torch generator and the tail
        estimator's bootstrap) through child seeds; the steps' own
        ``random_state`` parameters are replaced by these (as scikit-learn's
        ensembles do with their base estimator's). Use an int to make
        :meth:`to_dict` records reproducible.
    verbose : int, default=0
        Print one progress line per level (level, stage, status, bound, largest
        observed value, level time and elapsed time) when positive; silent by
        default.

    Attributes
    ----------
    certified_rho_ : float
        Largest certified level (0.0 when none was certified).
    certificate_ : LevelResult or None
        The result that certifies ``certified_rho_`` (the confirmation run when
        ``confirm=True``).
    confirmed_ : bool
        Whether ``certified_rho_`` passed the fresh confirmation run (always
        False when ``confirm=False`` or when ``max_time`` stopped the search
        first).
    stopped_reason_ : str
        Why the search ended: ``"converged"`` (bracket within ``rtol``), a sentence
        naming the spent ``max_time``, or the search's own sentence when it ended
        otherwise (its ``stopped_reason_``: e.g. every level up to the growth limit
        certified, or ``rho_high`` certified).
    history_ : pandas.DataFrame
        One row per level tried, in order.
    results_ : list of LevelResult
    sampler_, block_maxima_, tail_estimator_, search_ : estimators
        The validated clones of the steps (with ``confidence`` applied to the
        tail estimator). Each level samples and fits fresh clones of
        ``sampler_`` and ``tail_estimator_`` seeded by its own child seed, so
        these two stay unfitted; each level's fitted figures are in
        ``results_`` and ``history_``. ``search_`` holds the search's state
        (its ``stopped_reason_``).
    n_features_in_ : int
        State dimension.
    fit_time_ : float
        Wall time of :meth:`fit` in seconds.

    Notes
    -----
    What is exact: a counterexample (a state with ``V <= rho`` and ``Vdot >= 0``,
    rechecked in float64) proves that the level is *not* a valid Lyapunov
    sublevel set. The limit of ``Vdot / V`` at the origin (``core_rate``, from the
    Jacobian of ``f`` and the Hessian of ``V``, when that is positive definite and
    true) is a lower bound of the supremum on every level: when it is positive
    beyond rounding, a float64 counterexample along its direction rejects each
    level without sampling; otherwise each level's bound is raised to it when the
    chains' bound lies below (conservative: a chains' bound below an observed
    value still leaves the level inconclusive). What is
    statistical: a certificate says that an upper confidence bound of the
    supremum of the monitored quantity, computed from independent chain
    results, is negative. Each chain contributes one value: its
    polished best state after one small random perturbation (the sampler's
    ``dither``), so the values follow a continuous law whose right endpoint is
    the local maximum the chain reached. The default bound is the order-statistic
    bound with the structural tail exponent ``(d + 1) / 2`` (the GEV fit, its
    profile-likelihood bound and goodness of fit are reported beside it). It holds
    with the stated confidence under three assumptions: the chain results are
    independent (by construction: each is a function of its chain's start and
    noise and of the region only), the law of
    one chain's result has a power tail of exponent at most ``(d + 1) / 2`` below
    its endpoint, down to the top block maxima (assumed from the smoothness of
    ``f`` and ``V``, not tested: the goodness of fit tests the GEV model, which
    this bound does not use; the calibration is asymptotic), and the chains reach
    the basin of the global maximum with a share well above
    ``escape_mass = ln(1e4) / n_chains`` (not checkable; see the coverage evidence
    in each result). A thin region where ``Vdot > 0`` that no chain visits is
    invisible to every statistic; a basin that a share ``p`` of the chains reaches
    is missed with probability ``(1 - p)^n_chains``. That figure needs the chains
    in a basin to end concentrated at its maximum (as polishing makes them): when
    fewer than ``k_order`` block maxima come from the top basin and its values
    spread as widely as the gap to the next basin, the bound undercovers even when
    the basin was found, by at most that spread (see :doc:`/certificate`; the
    evidence warns below 10 chains at the highest maximum).

    What is assumed besides: in the sublevel formulation the chains do not sample
    the core ``{V < 1e-6 rho}`` (there ``Vdot / V`` is a 0/0 limit). It is covered
    by the linearization: ``Vdot / V`` tends to ``core_rate`` at the origin
    (exact), and the certificate assumes that the nonlinear terms do not change
    its sign inside the core (a feature of ``f`` smaller than the core, such as a
    second equilibrium within it, is invisible, like any region no chain visits).
    Without a positive definite Hessian of ``V`` at the origin (``V = |x|^4``, a
    candidate not twice differentiable at 0, or ``dim > 256`` without
    ``V.hessian_at_origin()``) nothing covers the core, which is then not small
    (for ``V = |x|^4`` a ball of 3% of the level's radius): such levels are
    inconclusive, never certified (a counterexample still rejects them), and
    :meth:`fit` returns 0 without searching. Parts of ``{V <= rho}`` away from the
    origin's star-shaped component (a separate ring of low ``V``) are neither
    searched nor certified. :meth:`predict` accepts a state when the first
    crossing of ``V = rho`` on its ray, found on a 48-point grid and refined by
    bisection, lies beyond it, and never a state with ``V > rho``: a thin
    excursion of ``V`` above ``rho`` that the grid steps over hides a nearer
    crossing, and the accepted set then reaches past the star-shaped component.

    A fitted certifier keeps a reference to ``V`` (:meth:`predict` evaluates it),
    so it pickles only when ``V`` does (a lambda does not); :meth:`to_dict` is the
    portable record of a certificate.

    References
    ----------
    P. Zanotta, P. Stinis, J. Drgona, "SCORE: Statistical Certification of Regions
    of Attraction via Extreme Value Theory".
    """

    _parameter_constraints = {
        "sampler": [HasMethods(["sample", "get_params", "set_params"]), None],
        "block_maxima": [HasMethods(["transform", "get_params"]), None],
        "tail_estimator": [HasMethods(["fit", "get_params", "set_params"]), None],
        "search": [HasMethods(["run", "get_params"]), None],
        "confidence": [Interval(Real, 0, 1, closed="neither"), None],
        "region": [StrOptions(set(REGION_KINDS))],
        "confirm": ["boolean"],
        "warm_start": ["boolean"],
        "looks": [Interval(Integral, 1, None, closed="left"), StrOptions({"auto"})],
        "max_time": [Interval(Real, 0, None, closed="neither"), None],
        "random_state": ["random_state"],
        "verbose": [Interval(Integral, 0, None, closed="left"), "boolean"],
    }

    def __init__(self, *, sampler=None, block_maxima=None, tail_estimator=None, search=None,
                 confidence=None, region="sublevel", confirm=True, looks="auto",
                 warm_start=False, max_time=None, random_state=None, verbose=0):
        self.sampler = sampler
        self.block_maxima = block_maxima
        self.tail_estimator = tail_estimator
        self.search = search
        self.confidence = confidence
        self.region = region
        self.confirm = confirm
        self.looks = looks
        self.warm_start = warm_start
        self.max_time = max_time
        self.random_state = random_state
        self.verbose = verbose

    # ------------------------------------------------------------------ steps
    _STEP_DEFAULTS = {"sampler": LangevinSampler, "block_maxima": BlockMaxima,
                      "tail_estimator": GEVTailEstimator, "search": BisectionSearch}

    def set_params(self, **params):
        """Set the parameters of this certifier and of its steps.

        As scikit-learn's, with one addition: a nested parameter of a step left at
        ``None`` (``sampler__temperature=0.1`` on ``ROACertifier()``) first sets the
        step to its default estimator (``LangevinSampler()``, ``BlockMaxima()``,
        ``GEVTailEstimator()``, ``BisectionSearch()``: what ``None`` means), so a
        default certifier is tuned and grid-searched like one built with explicit
        steps.

        Parameters
        ----------
        **params : dict
            Parameter names, nested ones as ``step__parameter``.

        Returns
        -------
        self : ROACertifier
        """
        for key in params:
            step, nested, _ = key.partition("__")
            if nested and step in self._STEP_DEFAULTS and step not in params \
                    and getattr(self, step, None) is None:
                setattr(self, step, self._STEP_DEFAULTS[step]())
        return super().set_params(**params)

    def _build_steps(self):
        """Validated clones of the four steps, before any work on the problem."""
        self._validate_params()
        sampler = clone(self.sampler) if self.sampler is not None else LangevinSampler()
        blocks = clone(self.block_maxima) if self.block_maxima is not None else BlockMaxima()
        tail = (clone(self.tail_estimator) if self.tail_estimator is not None
                else GEVTailEstimator())
        search = clone(self.search) if self.search is not None else BisectionSearch()
        for name, step, needed in (("sampler", sampler, ("random_state",)),
                                   ("tail_estimator", tail, ("confidence", "random_state"))):
            # the certifier sets these per level (child seeds, the test's confidence)
            missing = [p for p in needed if p not in step.get_params(deep=False)]
            if missing:
                raise TypeError(
                    f"{name} {type(step).__name__} has no parameter "
                    f"{', '.join(map(repr, missing))}: the certifier sets "
                    f"{' and '.join(needed)} of its {name} at every level")
        if self.confidence is not None:
            tail.set_params(confidence=self.confidence)
        for step in (sampler, blocks, tail, search):
            # a step's own parameter errors now, not after the first level's sampling
            if hasattr(step, "_parameter_constraints") and hasattr(step, "_validate_params"):
                step._validate_params()
        return sampler, blocks, tail, search

    # ------------------------------------------------------------------ checks
    @staticmethod
    def _check_block_count(sampler, blocks, tail=None):
        """Refuse, before any work, a sampler too small for the tail bound."""
        n, size = _chains_and_block(sampler, blocks)
        if not isinstance(n, Integral) or not isinstance(size, Integral):
            return
        if n < 1 or size < 1 or n < size:
            return  # the steps' own errors (raised at the first level) say what is wrong
        if n // size < MIN_BLOCK_MAXIMA:
            raise ValueError(
                f"n_chains={n} with block_size={size} gives {n // size} block maxima; the "
                f"tail bound needs at least {MIN_BLOCK_MAXIMA}: use n_chains >= "
                f"{MIN_BLOCK_MAXIMA * size} (the default is 1024) or a smaller block_size.")
        k = _k_order(tail)
        if k is not None and k > n // size:
            raise ValueError(
                f"tail_estimator k_order={k} exceeds the {n // size} block maxima of "
                f"n_chains={n} with block_size={size}: use n_chains >= {k * size} or a "
                "smaller k_order.")

    @staticmethod
    def _check_problem(system, V, dtype, device):
        dim = getattr(system, "dim", None)
        if not isinstance(dim, (int, np.integer)) or isinstance(dim, bool) or dim < 1:
            raise SystemShapeError(
                f"system must have a positive int attribute `dim`, got {dim!r}"
            )
        dim = int(dim)
        zero = torch.zeros(1, dim, dtype=dtype, device=device)
        probe = torch.full((3, dim), 0.1, dtype=dtype, device=device)
        probe[1] *= -1.0
        probe[2, ::2] *= -3.0
        with torch.no_grad():
            f0 = _call_user("system", system, zero)
            fp = _call_user("system", system, probe)
            v0 = _call_user("V", V, zero)
            vp = _call_user("V", V, probe)
            if dtype != torch.float64:
                # the checks at the origin and the counterexamples use float64 too
                p64 = probe.double()
                _call_user("system", system, p64)
                _call_user("V", V, p64)
        for name, out, x, trailing in (("system", fp, probe, (dim,)), ("V", vp, probe, ())):
            if not isinstance(out, torch.Tensor):
                raise SystemShapeError(
                    f"{name} must return a torch tensor, got {type(out).__name__}")
            if tuple(out.shape) != (x.shape[0],) + trailing:
                raise SystemShapeError(
                    f"{name} returned shape {tuple(out.shape)} for a batch of shape "
                    f"{tuple(x.shape)}; expected {(x.shape[0],) + trailing}")
            if out.dtype != x.dtype:
                raise SystemShapeError(
                    f"{name} returned {out.dtype} for a {x.dtype} batch: it must compute in "
                    "the dtype of its input (roacert evaluates in float64 and in the "
                    "sampler's dtype; convert a torch.nn.Module with .double() and cast its "
                    "input, e.g. x.to(weight.dtype), or return out.to(x.dtype))")
        f0 = f0.detach().double().cpu().numpy().ravel()
        if not np.all(np.isfinite(f0)) or np.max(np.abs(f0)) > EQUILIBRIUM_ATOL:
            raise NotAnEquilibriumError(
                f"f(0) = {np.array2string(f0, precision=3)} is not zero: the origin must be an"
                " equilibrium. Shift the state so that the equilibrium is at the origin."
            )
        v0 = float(v0.reshape(-1)[0])
        if not np.isfinite(v0) or abs(v0) > 1e-12:
            raise NotPositiveDefiniteError(
                f"V(0) = {v0:.3g}; a Lyapunov candidate must vanish at the origin."
            )
        vp = vp.detach().double().cpu().numpy()
        if not np.all(np.isfinite(vp)):
            raise NonFiniteValueError(f"V returned {vp} at the probe states {probe.tolist()}.")
        if np.any(vp <= 0):
            bad = probe[int(np.argmin(vp))].tolist()
            raise NotPositiveDefiniteError(
                f"V(x) = {vp.min():.3g} <= 0 at x = {bad} != 0: a Lyapunov candidate must be "
                "positive away from the origin.")
        A = _call_user("system", functools.partial(jacobian_at_origin, device=device), system)
        if not np.any(A):
            x = torch.full((1, dim), 0.1, dtype=torch.float64, device=device,
                           requires_grad=True)
            out = _call_user("system", system, x)
            if not out.requires_grad:
                raise SystemShapeError(
                    "system's output does not depend on its input through autograd (its "
                    "Jacobian at the origin is zero and its output has no gradient): do "
                    "not detach, convert to numpy, or wrap in torch.no_grad() inside f")
        return dim, A

    # ------------------------------------------------------------------ one level
    def _look_sizes(self, sampler, dim, blocks=None, tail=None):
        """Cumulative chain counts of the looks at one level (``None``: one look).

        A look needs ``_MIN_LOOK_BLOCKS`` block maxima, and at least the tail
        estimator's ``k_order`` when it sets one.
        """
        n, block = _chains_and_block(sampler, blocks)
        min_blocks = max(_MIN_LOOK_BLOCKS, _k_order(tail) or 0)
        block = 1 if block is None else block
        looks = self.looks
        if looks == "auto":
            looks = 2 if dim >= _AUTO_LOOKS_MIN_DIM else 1
        if not isinstance(n, Integral) or looks == 1:
            return None
        # each look has 4 times the chains of the one before it, the last has all
        # a look needs min_blocks block maxima; smaller ones are dropped
        fractions = [4.0 ** -(looks - 1 - k) for k in range(looks)]
        sizes = sorted({int(round(n * fr)) for fr in fractions[:-1]
                        if round(n * fr) >= min_blocks * int(block)} | {int(n)})
        return sizes if len(sizes) > 1 else None

    def _certify(self, rho, steps, geometry, seed, stage, warm=None, tests=1):
        """One level: ``(LevelResult, chain states)``; ``warm`` is ``(states, rho)``.

        ``geometry`` is the level-independent :class:`Region` of :meth:`_prepare`.
        ``tests`` is the number of tests sharing the error budget ``1 - c`` by the
        union bound (the confirmation's candidate levels): this one is run at
        confidence ``1 - (1 - c) / tests`` (``tail["test_confidence"]``); the
        result's ``confidence`` stays ``c``, the procedure's.
        """
        sampler, blocks, tail_proto, _ = steps
        t0 = time.perf_counter()
        region = geometry.at_level(rho)
        stated = tail_proto.get_params()["confidence"]
        confidence = 1.0 - (1.0 - stated) / int(tests)
        common = dict(rho=float(rho), confidence=stated, region=self.region,
                      seed=int(seed), stage=stage)
        kwargs = {} if warm is None else {"warm_start": warm}
        sizes = self._look_sizes(sampler, region.dim, blocks, tail_proto)
        x_core = region.core_counterexample()
        if x_core is not None:
            # Vdot / V tends to core_rate > 0 at the origin: every level is refuted,
            # here by a float64 counterexample along its direction, without sampling
            res = LevelResult(
                status="rejected", upper_bound=np.nan, counterexample=x_core,
                max_observed=region.monitored_at(x_core),
                reason=(f"counterexample along the linearization's top direction: Vdot / V "
                        f"tends to {region.core_rate:.6g} > 0 at the origin (every level "
                        "fails)"),
                evidence={"core_rate": region.core_rate}, **common)
            res.time_s = time.perf_counter() - t0
            return res, np.empty((0, region.dim))
        try:
            res, states = self._certify_looks(region, steps, seed, sizes, confidence,
                                              common, kwargs, t0, warm)
            res.tail["test_confidence"] = confidence
            res.tail["n_tests"] = int(tests)
            return res, states
        except (UnboundedLevelSetError, NonFiniteValueError) as exc:
            # a state of the level where f or V is not finite, or a ray along which
            # V stays below rho: no statement about this level (nor any larger one,
            # whose set contains it) can be made, and the search goes below it
            res = LevelResult(
                status="inconclusive", upper_bound=np.inf, counterexample=None,
                max_observed=np.nan, reason=f"{type(exc).__name__}: {exc}",
                evidence={"error": type(exc).__name__}, **common)
            res.time_s = time.perf_counter() - t0
            res.evidence["warm_started"] = warm is not None
            return res, np.empty((0, region.dim))

    def _certify_looks(self, region, steps, seed, sizes, confidence, common, kwargs, t0,
                       warm):
        """The sampling and decision of :meth:`_certify` (one look, or ``sizes``)."""
        sampler, blocks, tail_proto, _ = steps
        if sizes is None:
            sample = clone(sampler).set_params(random_state=seed).sample(region, **kwargs)
            res = self._decide(sample, region, blocks, tail_proto, seed, confidence, common)
            res.time_s = time.perf_counter() - t0
            res.evidence["warm_started"] = warm is not None
            return res, sample.states
        # Sequential looks: the chains run in groups; after each group the bound of
        # all chains so far is computed at confidence 1 - (1 - c) / looks, and the
        # level stops at the first look that certifies (or at a counterexample). By
        # the union bound over the looks the level's error probability stays 1 - c.
        look_conf = 1.0 - (1.0 - confidence) / len(sizes)
        look_seeds = np.random.RandomState(seed).randint(np.iinfo(np.int32).max,
                                                         size=len(sizes))
        parts, done = [], 0
        for k, (size, look_seed) in enumerate(zip(sizes, look_seeds, strict=True)):
            part = clone(sampler).set_params(n_chains=size - done, random_state=int(look_seed))
            parts.append(part.sample(region, **kwargs))
            done = size
            sample = merge_samples(parts)
            res = self._decide(sample, region, blocks, tail_proto, int(look_seed), look_conf,
                               common)
            res.tail["look"] = k + 1
            res.tail["n_looks"] = len(sizes)
            res.tail["look_confidence"] = look_conf
            res.evidence["look"] = k + 1
            if res.status != "inconclusive" or k + 1 == len(sizes):
                break
        res.time_s = time.perf_counter() - t0
        res.evidence["warm_started"] = warm is not None
        return res, sample.states

    def _decide(self, sample, region, blocks, tail_proto, seed, confidence, common):
        """The level's status from one sample: counterexample, bound and tail checks."""
        common = dict(common, max_observed=sample.max_observed)
        if sample.counterexample is not None:
            return LevelResult(
                status="rejected", upper_bound=np.nan, counterexample=sample.counterexample,
                reason="counterexample: a state with V <= rho and Vdot >= 0",
                evidence=coverage_evidence(sample, region.manifold_dim), **common)
        maxima = blocks.transform(sample.values)
        tail = clone(tail_proto).set_params(random_state=seed, confidence=confidence)
        tail.fit(maxima, dimension=region.manifold_dim)
        shape = float(getattr(tail, "shape_", np.nan))
        common["evidence"] = coverage_evidence(
            sample, region.manifold_dim, fitted_shape=shape if np.isfinite(shape) else None,
            n_blocks=len(maxima))
        if not hasattr(tail, "upper_bound_"):
            raise TypeError(f"tail_estimator {type(tail).__name__} set no upper_bound_ in fit")
        # a tail estimator that tests a GEV model says so (relies_on_gev_, or by
        # reporting gof_passed_ or converged_); its fit must then report both
        relies_on_gev = bool(getattr(tail, "relies_on_gev_", hasattr(tail, "gof_passed_")
                                     or hasattr(tail, "converged_")))
        missing = [a for a in ("converged_", "gof_passed_") if not hasattr(tail, a)]
        if relies_on_gev and missing:
            raise TypeError(
                f"tail_estimator {type(tail).__name__} relies on a GEV model but set no "
                f"{' or '.join(missing)} in fit: the certifier cannot check its fit")

        def stat(name):
            value = getattr(tail, name, None)
            return np.nan if value is None else float(value)

        stats = {
            "shape": stat("shape_"), "loc": stat("loc_"), "scale": stat("scale_"),
            "endpoint": stat("endpoint_"), "upper_bound": float(tail.upper_bound_),
            "bound_profile": stat("bound_profile_"),
            "bound_order_statistic": stat("bound_order_statistic_"),
            "gof_pvalue": stat("gof_pvalue_"), "n_blocks": int(len(maxima)),
            "converged": bool(getattr(tail, "converged_", True)),
            "at_boundary": getattr(tail, "at_boundary_", None),
            "infinite_reason": getattr(tail, "infinite_reason_", None),
        }
        stats["bound_method"] = getattr(tail, "bound_method_", None)
        stats["atoms"] = getattr(tail, "atoms_", None)
        bound = float(tail.upper_bound_)
        if np.isfinite(bound) and bound < sample.max_observed <= bound + _TIE_RTOL * max(
                abs(bound), abs(sample.max_observed)):
            # a tie at the top seen through rounding (the same atom evaluated at two
            # points): the observed value is a valid lower bound of the supremum, so
            # raising the bound to it is conservative
            bound = float(sample.max_observed)
            stats["upper_bound"] = bound
        stats["upper_bound_chains"] = bound
        stats["core_rate"] = np.nan if region.core_rate is None else region.core_rate
        stats["core_floor"] = False
        if region.core_rate is not None and np.isfinite(bound) and bound < region.core_rate:
            # the supremum is at least the limit at the origin (exact, from the
            # linearization), which the chains see only from outside the core:
            # raising the bound to it is conservative
            bound = float(region.core_rate)
            stats["upper_bound"] = bound
            stats["core_floor"] = True
        if not np.isfinite(bound):
            status, reason = "inconclusive", (stats["infinite_reason"]
                                              or "the upper bound is infinite")
        elif relies_on_gev and not tail.converged_:
            status, reason = "inconclusive", "the tail fit did not converge"
        elif relies_on_gev and not tail.gof_passed_:
            status, reason = "inconclusive", (
                f"goodness of fit rejected the GEV model (p = {stats['gof_pvalue']:.3g})")
        elif stats["upper_bound_chains"] < sample.max_observed:
            # judged on the chains' own bound: the floor at the limit at the origin
            # is a lower bound of the supremum, never evidence for an upper one
            status, reason = "inconclusive", (
                f"the upper bound {stats['upper_bound_chains']:.6g} lies below a value the "
                f"sampler observed ({sample.max_observed:.6g}): the tail model does not "
                "hold here")
        elif bound >= 0 and stats["core_floor"]:
            status, reason = "inconclusive", (
                f"the limit of Vdot / V at the origin, {bound:.4g}, is not negative: the "
                "linearization does not prove a negative decay ratio near the origin (a "
                "marginal linear part), so no level has a negative bound")
        elif bound >= 0:
            status, reason = "inconclusive", (
                f"upper bound {bound:.4g} is not negative (no counterexample seen)")
        elif region.kind == "sublevel" and region.core_rate is None:
            # the chains stay out of the core {V < 1e-6 rho}; only the limit at the
            # origin of a locally quadratic V covers it (V = |x|^4: the core is 3% of
            # the level's radius, where a second equilibrium went unseen)
            status, reason = "inconclusive", (
                "V's Hessian at the origin is not positive definite (or not available: "
                "dim > 256 without V.hessian_at_origin()), so nothing covers the core "
                "{V < 1e-6 rho} that the chains do not sample; the bound "
                f"{bound:.4g} < 0 holds only outside it")
        else:
            status, reason = "certified", (
                f"upper bound {bound:.4g} < 0 at {confidence:g} ({stats['bound_method']}"
                + (", tied maxima: the monitored quantity is flat at its top"
                   if stats["atoms"] else "")
                + (", raised to the limit at the origin" if stats["core_floor"] else "")
                + ")")
        return LevelResult(status=status, reason=reason, upper_bound=bound,
                           counterexample=None, tail=stats,
                           maxima=np.asarray(maxima, dtype=float).copy(), **common)

    def _prepare(self, system, V):
        """Steps, dimension and the level-independent geometry.

        The geometry is a :class:`Region` (whitening, seed rays, the whitened
        forms of the structured paths) that every level copies with
        :meth:`Region.at_level`: its matrices cost seconds at ``N`` in the
        thousands and do not depend on the level.
        """
        steps = self._build_steps()
        self._check_block_count(*steps[:3])
        dtype, device = _dtype_of(steps[0]), _device_of(steps[0])
        try:
            torch.zeros(1, dtype=dtype, device=device)
        except (RuntimeError, AssertionError, TypeError) as exc:
            raise ValueError(
                f"sampler device={device!r} cannot be used on this machine: {exc}") from None
        dim, A = self._check_problem(system, V, dtype, device)
        H = _hessian_at_origin(V, dim, device=device)
        # an unstable or marginal linearization leaves nothing to certify; V's
        # Hessian usually proves stability by Lyapunov's inequality at a sixth of
        # the cost of the eigenvalues (seconds at N in the thousands)
        if H is None or not lyapunov_proves_hurwitz(A, 0.5 * H):
            check_hurwitz(A)
        transform = (preconditioner(V, dim, hessian=H)
                     if getattr(steps[0], "precondition", True) else None)
        # the linearization's stationary directions (start rays) and, where V's
        # Hessian is positive definite, the limit of Vdot / V at the origin along the
        # top one: a lower bound of the supremum on every sublevel set (the chains
        # approach the origin only down to the core, and from outside)
        core, directions = None, None
        seeded = bool(getattr(steps[0], "linearization_starts", 0))
        if H is not None and np.all(np.isfinite(H)) and _definite_with_margin(
                0.5 * (H + H.T), 0.0):
            values, vecs = linearization_directions(A, H, transform, return_values=True)
            core = ((float(values[0]), vecs[0], float(np.max(np.abs(values))))
                    if np.all(np.isfinite(values)) else None)
            directions = vecs if seeded else None
        elif seeded:
            directions = linearization_directions(A, H, transform)
        geometry = Region(system, V, 1.0, kind=self.region, transform=transform, dtype=dtype,
                          device=device, directions=directions, core=core)
        if self.region == "sublevel" and core is None:
            warnings.warn(
                "V's Hessian at the origin is not positive definite (or not available: "
                "dim > 256 without V.hessian_at_origin()), so no level can be certified: "
                "the chains do not sample the core {V < 1e-6 rho}, and only the "
                "linearization of a locally quadratic V covers it. fit returns 0 without "
                "searching; certify_level can still reject a level by a counterexample.",
                RuntimeWarning, stacklevel=3)
        return steps, dim, geometry

    def certify_level(self, system, V, rho, random_state=None):
        """Certify one fixed level, without search.

        Parameters
        ----------
        system : callable with int attribute ``dim``
        V : callable
        rho : float
            Level, positive.
        random_state : int, RandomState instance or None, default=None
            Overrides the estimator's ``random_state`` for this call.

        Returns
        -------
        LevelResult
        """
        rho = float(rho)
        if not np.isfinite(rho) or rho <= 0:
            raise ValueError(f"rho must be a positive finite level, got {rho!r}")
        steps, _, geometry = self._prepare(system, V)
        rs = self.random_state if random_state is None else random_state
        seed = check_random_state(rs).randint(np.iinfo(np.int32).max)
        return self._certify(rho, steps, geometry, seed, "single")[0]

    # ------------------------------------------------------------------ search
    def fit(self, system, V):
        """Find the largest certified level of ``V`` for ``system``.

        Parameters
        ----------
        system : callable with int attribute ``dim``
            Maps a ``(batch, dim)`` tensor to ``(batch, dim)``.
        V : callable
            Maps ``(batch, dim)`` to ``(batch,)``, positive definite, ``V(0) = 0``.

        Returns
        -------
        self : ROACertifier
        """
        t_start = time.perf_counter()
        # a fit that fails must not leave a previous fit's level attached to the new
        # problem: the fitted state is rebuilt from nothing
        self._clear_fit()
        steps, dim, geometry = self._prepare(system, V)
        rng = check_random_state(self.random_state)
        self.results_ = []
        self.sampler_, self.block_maxima_, self.tail_estimator_, self.search_ = steps
        self.n_features_in_ = dim
        self._V = V
        self._identity = _identities(system, V)
        deadline = None if self.max_time is None else t_start + float(self.max_time)
        warm = {"states": None, "rho": None}

        def certify(rho, stage, tests=1):
            if deadline is not None and self.results_ and time.perf_counter() >= deadline:
                raise _TimeBudgetExceeded
            seed = rng.randint(np.iinfo(np.int32).max)
            # the confirmation run always starts fresh: its chains must not depend on
            # the data that chose the level
            use_warm = self.warm_start and stage != "confirm" and warm["states"] is not None
            res, states = self._certify(rho, steps, geometry, seed, stage,
                                        warm=(warm["states"], warm["rho"]) if use_warm
                                        else None, tests=tests)
            if stage != "confirm" and len(states):
                warm["states"], warm["rho"] = states, float(rho)
            self.results_.append(res)
            if self.verbose:
                print(f"[roacert] {len(self.results_):>3} rho={rho:<11.6g} {stage:<10} "
                      f"{res.status:<13} bound={res.upper_bound:<11.4g} "
                      f"max={res.max_observed:<11.4g} {res.time_s:6.1f}s "
                      f"(elapsed {time.perf_counter() - t_start:.1f}s)"
                      f"{'' if res.certified else ' ' + res.reason}", flush=True)
            return res.certified

        self.confirmed_ = False
        self.stopped_reason_ = "converged"
        if self.region == "sublevel" and geometry.core_rate is None:
            # no level can be certified (warned in _prepare): the search would only
            # sample levels bound to be inconclusive
            self.stopped_reason_ = (
                "not searched: V's Hessian at the origin is not positive definite (or "
                "not available), so nothing covers the core {V < 1e-6 rho} and no level "
                "can be certified; certify_level still looks for counterexamples")
            self.history_ = pd.DataFrame()
            self.fit_time_ = time.perf_counter() - t_start
            self.certified_rho_, self.certificate_ = 0.0, None
            return self
        try:
            try:
                rho = self.search_.run(certify)
            except _TimeBudgetExceeded:
                rho = self._best_certified()
                self.stopped_reason_ = (
                    f"max_time={self.max_time:g} s spent after {len(self.results_)} levels: "
                    "the search stopped early; the level is the largest certified so far "
                    "and was not confirmed by a fresh run")
                certificate = self._last_certified(rho)
            else:
                self.stopped_reason_ = getattr(self.search_, "stopped_reason_", "converged")
                certificate = self._last_certified(rho)
                if not rho >= 0 or (rho > 0 and certificate is None):
                    # a custom search must return a level it had certified (or 0)
                    raise ValueError(
                        f"the search returned rho = {rho!r}, a level no certify() call "
                        "certified in this fit; a search's run(certify) must return one of "
                        "the levels certify returned True for, or 0")
                if self.confirm and rho > 0:
                    n_before = len(self.results_)
                    try:
                        rho, certificate = self._confirm(certify, rho)
                        self.confirmed_ = certificate is not None
                    except _TimeBudgetExceeded:
                        rho, certificate, self.stopped_reason_ = \
                            self._unconfirmed(rho, self.results_[n_before:])
        finally:
            # also on KeyboardInterrupt or an error: keep every level finished so far
            self.history_ = pd.DataFrame([r.to_record() for r in self.results_])
            self.fit_time_ = time.perf_counter() - t_start
        self.certified_rho_ = float(rho)
        self.certificate_ = certificate
        failed = [r for r in self.results_ if r.evidence.get("error")]
        if failed and rho <= 0:
            warnings.warn(
                f"No level was certified, and {len(failed)} of {len(self.results_)} levels "
                f"could not be evaluated; the first: rho = {failed[0].rho:.6g}: "
                f"{failed[0].reason}", RuntimeWarning, stacklevel=2)
        return self

    def _clear_fit(self):
        """Drop every fitted attribute (those ending in ``_``) and the fitted problem."""
        for name in list(vars(self)):
            if (name.endswith("_") and not name.startswith("__")) or name in ("_V",
                                                                              "_identity"):
                delattr(self, name)

    def __sklearn_is_fitted__(self):
        # fitted only once a fit has finished: an interrupted fit keeps history_
        # and results_ (the levels finished so far) but no certified level
        return hasattr(self, "certified_rho_")

    def _unconfirmed(self, rho, confirm_runs):
        """Level, certificate and reason when the budget ends inside the confirmation.

        The confirmation runs that finished all failed (a success ends it), and a
        fresh run that does not certify a level is evidence against it, a
        counterexample a proof: the level kept is the largest one certified by the
        search below every level a finished confirmation run failed and every
        refuted level, unconfirmed.
        """
        if not confirm_runs:
            return rho, self._last_certified(rho), (
                f"max_time={self.max_time:g} s spent before the confirmation run: the "
                "level was certified once by the search and not confirmed by a fresh run")
        kept = self._best_certified(below=min(r.rho for r in confirm_runs))
        tried = ", ".join(f"{r.rho:.6g} {r.status}" for r in confirm_runs)
        return kept, self._last_certified(kept), (
            f"max_time={self.max_time:g} s spent during the confirmation run ({tried}): "
            f"the level is the largest certified by the search below those, not confirmed "
            "by a fresh run")

    def _best_certified(self, below=np.inf):
        # largest certified level below every level refuted by a counterexample
        # (and below ``below``)
        refuted = min(min((r.rho for r in self.results_ if r.status == "rejected"),
                          default=np.inf), below)
        levels = [r.rho for r in self.results_ if r.certified and r.rho < refuted]
        return max(levels) if levels else 0.0

    def _last_certified(self, rho):
        for res in reversed(self.results_):
            if res.certified and res.rho == rho:
                return res
        return None

    def _confirm(self, certify, rho, max_attempts=3):
        """Re-test the chosen level with fresh chains, stepping down on failure.

        Tries the certified levels at or below ``rho`` from the top, then levels
        ``rho (1 - rtol)^j`` below them, at most ``max_attempts`` in all; a level
        counts only if this fresh, independent run certifies it too. The
        candidates are fixed before any is tested, and each test runs at
        confidence ``1 - (1 - c) / len(candidates)``: stepping down stops at the
        first level certified, so up to every candidate may be tested, and by the
        union bound the probability that a wrong level is confirmed stays at most
        ``1 - c`` whatever the search's data (at ``1 - c`` each, three wrong
        candidates would give up to ``3 (1 - c)``).
        """
        levels = sorted({r.rho for r in self.results_ if r.certified and r.rho <= rho},
                        reverse=True)
        rtol = float(self.search_.get_params().get("rtol", 0.01))
        j = 1
        while len(levels) < max_attempts:
            levels.append(rho * (1.0 - rtol) ** j)
            j += 1
        candidates = sorted(set(levels), reverse=True)[:max_attempts]
        for level in candidates:
            if certify(level, "confirm", tests=len(candidates)):
                return level, self.results_[-1]
        return 0.0, None

    # ------------------------------------------------------------------ use
    def predict(self, X):
        """Whether each state lies in the certified set.

        Parameters
        ----------
        X : array-like of shape (n_samples, dim)

        Returns
        -------
        inside : ndarray of bool of shape (n_samples,)
            True where ``x`` lies in the star-shaped component of
            ``{V <= certified_rho_}`` that was certified.
        """
        return self._radial_ratio(X) <= 1.0

    def _radial_ratio(self, X):
        """``|x| / s(x / |x|)`` in the candidate's coordinates: at most 1 inside the set.

        ``s(u)`` is the distance along the ray ``u`` to the first ``V = rho``, so the
        ratio is 0 at the origin and 1 on the boundary of the certified star-shaped
        component; ``inf`` everywhere when nothing is certified. It is
        continuous where the boundary is, which :func:`roacert.plotting.
        plot_certified_region` uses to draw it smooth.
        """
        check_is_fitted(self, "certified_rho_")
        X = np.asarray(X, dtype=float)
        if X.ndim != 2 or X.shape[1] != self.n_features_in_:
            raise ValueError(
                f"X must have shape (n_samples, {self.n_features_in_}), got {X.shape}")
        if not np.all(np.isfinite(X)):
            row = int(np.nonzero(~np.isfinite(X).all(axis=1))[0][0])
            raise ValueError(f"X must be finite; row {row} is {X[row].tolist()}")
        if self.certified_rho_ <= 0:  # nothing certified, the origin neither
            return np.full(X.shape[0], np.inf)
        dtype = _dtype_of(self.sampler_)
        y = torch.as_tensor(X, dtype=dtype)
        r = torch.linalg.vector_norm(y, dim=1)
        nz = r > 0
        ratio = torch.where(nz, torch.inf, 0.0).to(torch.float64)
        if not torch.any(nz):
            return ratio.numpy()
        region = Region(_DimOnly(self.n_features_in_), self._V, self.certified_rho_,
                        dtype=dtype, device=_device_of(self.sampler_))
        y, r = y.to(region.device), r.to(region.device)
        u = y[nz] / r[nz, None]
        ratio[nz.cpu()] = (r[nz] / region.radial_crossing(u)).cpu().to(torch.float64)
        # the crossing is found on a grid along each ray, which can step over a thin
        # excursion of V above rho: a state with V > rho is never inside
        with torch.no_grad():
            v = self._V(torch.as_tensor(X, dtype=torch.float64, device=region.device))
        v = v.detach().cpu().to(torch.float64).reshape(-1)
        above = v > self.certified_rho_
        ratio = torch.where(above, torch.maximum(ratio, torch.sqrt(v / self.certified_rho_)),
                            ratio)
        return ratio.numpy()

    def score(self, X, y=None):
        """Monte-Carlo share of the true region of attraction certified (greater is better).

        Parameters
        ----------
        X : array-like of shape (n_samples, dim)
            States, e.g. drawn uniformly from a box.
        y : array-like of bool of shape (n_samples,), optional
            Whether each state is in the true region of attraction.

        Returns
        -------
        score : float
            With ``y``: the share of true-ROA states that are certified (an
            estimate of the certified share kappa of the true ROA), in
            ``[0, 1]``, when no certified state lies outside the true ROA. A
            certificate that claims states outside it is wrong, whatever it
            covers: it scores minus the share of the states outside the true ROA
            that it claims, in ``[-1, 0)``, below every sound certificate. Without
            ``y``: the share of ``X`` that is certified, a size that says nothing
            of soundness (use it to compare certificates known to be sound).

        Notes
        -----
        ``y`` is ground truth (e.g. from simulation): states near the boundary of
        the true region that it mislabels can make a sound certificate score
        negative only if the certified set reaches them.
        """
        inside = self.predict(X)
        if y is None:
            return float(np.mean(inside))
        y = np.asarray(y, dtype=bool)
        if y.shape != inside.shape:
            raise ValueError(f"y must have shape {inside.shape}, got {y.shape}")
        if not np.any(y):
            raise ValueError("y marks no state as inside the region of attraction")
        false = np.sum(inside & ~y)
        if false:
            return -float(false / np.sum(~y))
        return float(np.sum(inside & y) / np.sum(y))

    # ------------------------------------------------------------------ records
    def to_dict(self):
        """The certificate as an audit record (JSON-serialisable dict).

        Returns
        -------
        record : dict
            ``kind`` and ``format`` (layout version); ``certified_rho``,
            ``confidence``, ``region``, ``confirmed``, ``stopped_reason``;
            ``certificate`` (the certifying :class:`LevelResult`, all fields:
            tail statistics, bound method, coverage evidence, seed); ``history``
            (every level tried, in order, all fields); ``params`` (class and
            parameters of the certifier and of every step, for
            :meth:`from_record`); ``system`` and ``candidate`` (class, ``repr``
            and SHA-256 fingerprint of their parameters); ``environment``
            (versions of roacert, torch, numpy, scipy, scikit-learn, platform,
            device); ``fit_time_s``.

        Notes
        -----
        Re-running ``ROACertifier.from_record(record).fit(system, V)`` with the
        same system, candidate and an integer ``random_state`` reproduces the
        history bit for bit on the same machine and library versions;
        across machines, floating-point reductions may differ in the last bits
        and chains may then take other paths (the statuses and bounds agree
        to the sampling error, not bit for bit).
        """
        check_is_fitted(self, "certified_rho_")
        from roacert._record import RECORD_FORMAT, environment, params_to_record

        cr = self.certificate_
        return {
            "kind": "roacert.certificate",
            "format": RECORD_FORMAT,
            "certified_rho": float(self.certified_rho_),
            "confidence": cr.confidence if cr is not None else self.tail_estimator_.confidence,
            "region": self.region,
            "confirmed": bool(self.confirmed_),
            "stopped_reason": self.stopped_reason_,
            "certificate": cr.to_dict() if cr is not None else None,
            "history": [r.to_dict() for r in self.results_],
            "params": params_to_record(self),
            "system": self._identity["system"],
            "candidate": self._identity["candidate"],
            "environment": environment(_device_of(self.sampler_)),
            "fit_time_s": float(self.fit_time_),
        }

    def to_json(self, path=None, indent=1):
        """The record of :meth:`to_dict` as JSON text, written to ``path`` if given.

        Parameters
        ----------
        path : str or path-like or None, default=None
            File to write.
        indent : int, default=1

        Returns
        -------
        text : str
        """
        import json

        text = json.dumps(self.to_dict(), indent=indent)
        if path is not None:
            with open(path, "w", encoding="utf-8") as fh:
                fh.write(text)
        return text

    @classmethod
    def from_record(cls, record):
        """Unfitted certifier with the parameters stored in a record.

        Parameters
        ----------
        record : dict or str or path-like
            Output of :meth:`to_dict`, or JSON text / a file from :meth:`to_json`.

        Returns
        -------
        certifier : ROACertifier
            Fit it on the same system and candidate to reproduce the record
            (compare their fingerprints with :func:`roacert.fingerprint`).
        """
        from roacert._record import check_record, load_certificate, params_from_record

        record = check_record(record) if isinstance(record, dict) else load_certificate(record)
        est = params_from_record(record["params"])
        if not isinstance(est, cls):
            raise ValueError(f"the record holds a {type(est).__name__}, not a {cls.__name__}")
        return est


def _chains_and_block(sampler, blocks):
    """``(n_chains, block_size)`` of the steps, ``None`` for what a step does not say."""
    n = sampler.get_params().get("n_chains") if hasattr(sampler, "get_params") else None
    size = (blocks.get_params().get("block_size") if hasattr(blocks, "get_params")
            else None)
    return n, size


def _call_user(name, fn, x):
    """``fn(x)``, with a user's error turned into one naming ``name`` and the input."""
    try:
        return fn(x)
    except RoacertError:
        raise
    except Exception as exc:
        what = (f"a {tuple(x.shape)} {x.dtype} batch" if isinstance(x, torch.Tensor)
                else "the system (the Jacobian at the origin, float64)")
        hint = ""
        if "dtype" in str(exc) or "Double" in str(exc) or "Float" in str(exc):
            hint = (" (roacert evaluates f and V in float64 for the checks at the origin "
                    "and the counterexamples, and in the sampler's dtype: a "
                    "torch.nn.Module must accept both, e.g. module.double() and "
                    "x.to(weight.dtype))")
        raise SystemShapeError(
            f"{name} failed on {what}: {type(exc).__name__}: {exc}{hint}") from exc


def _identities(system, V):
    from roacert._record import describe

    try:
        return {"system": describe(system), "candidate": describe(V)}
    except Exception as exc:  # identity is for audits; never block a fit on it
        msg = f"fingerprint failed: {type(exc).__name__}: {exc}"
        return {"system": {"repr": repr(system), "fingerprint": None, "error": msg},
                "candidate": {"repr": repr(V), "fingerprint": None, "error": msg}}


class _DimOnly:
    """A stand-in system for geometry that needs only the dimension."""

    def __init__(self, dim):
        self.dim = dim

    def __call__(self, x):  # pragma: no cover - never called by radial_crossing
        raise RuntimeError("geometry-only system")


def _dtype_of(sampler):
    return resolve_dtype(getattr(sampler, "dtype", "float64"))


def _k_order(tail):
    """The tail estimator's ``k_order`` when it is an int, else None."""
    k = tail.get_params().get("k_order") if hasattr(tail, "get_params") else None
    return int(k) if isinstance(k, Integral) and not isinstance(k, bool) else None


def _device_of(sampler):
    return getattr(sampler, "device", "cpu")
