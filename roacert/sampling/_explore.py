"""The exploration phase of a level: continuation from large levels down to it.

A peak of the monitored quantity whose basin is thin at the tested level can
have a wide basin at larger levels (a higher-order term of ``f`` dominates far
from the origin). :func:`explore_level` runs a small population of chains at
``rho * ratio``, keeps where they ended, and carries those states down through
geometrically spaced intermediate levels to ``rho``, each stage a short run
warm-started from the stage before (states scaled radially to the stage's
level). Its only output is a set of points at the tested level: a component
of the start law (:class:`~roacert.sampling._starts.StartLaw`) from which the
certification chains then draw their starts independently, so that, given the
exploration, they stay independent and identically distributed
(:doc:`/certificate`, "Where the chains start").
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np
from sklearn.base import clone
from sklearn.utils import check_random_state

from roacert.exceptions import NonFiniteValueError, UnboundedLevelSetError

__all__ = ["Exploration", "explore_level", "exploration_levels"]


@dataclass
class Exploration:
    """What the exploration of one level found.

    Attributes
    ----------
    states : ndarray of shape (m, dim)
        End states (original coordinates) of the last stage, at the tested level:
        the explored start points; empty when every stage failed.
    rho : float
        The tested level.
    max_value : float
        Largest float64 value of the monitored quantity the last stage observed
        at the tested level (``-inf`` when it did not run).
    counterexample : ndarray of shape (dim,) or None
        A verified counterexample at the tested level, found by the last stage.
    levels : list of float
        The stages' levels, largest first; a stage whose level set is unbounded,
        or where ``f`` or ``V`` is not finite, is skipped and not listed.
    time_s : float
    n_evaluations : int
        Evaluations of the monitored quantity over all stages.
    """

    states: np.ndarray
    rho: float
    max_value: float
    counterexample: np.ndarray | None
    levels: list
    time_s: float
    n_evaluations: int = 0

    def warm_start(self):
        """``(states, rho)`` in the format of a sampler's ``warm_start``, or None."""
        return (self.states, self.rho) if len(self.states) else None


def exploration_levels(rho, ratio, n_stages):
    """Levels ``rho * ratio^(k / n_stages)``, ``k = n_stages, ..., 0`` (largest first)."""
    k = np.arange(int(n_stages), -1, -1)
    return [float(rho) * float(ratio) ** (float(i) / int(n_stages)) for i in k]


def explore_level(sampler, region, random_state, *, n_chains=256, ratio=100.0, n_stages=4,
                  n_steps=75):
    """Explore ``region``'s level by continuation from ``ratio`` times it.

    Parameters
    ----------
    sampler : LangevinSampler
        Cloned for each stage with ``n_chains`` chains, ``n_steps`` Langevin steps
        (``n_steps`` of the first stage, ``n_warm_steps`` of the warm-started ones),
        every chain of a later stage warm-started, and no exploration of its own.
    region : Region
        The tested level's region (not modified).
    random_state : int, RandomState instance or None
        Draws one seed per stage.
    n_chains : int, default=256
    ratio : float, default=100.0
        Largest level of the continuation, relative to the tested one.
    n_stages : int, default=4
        Geometric steps from ``rho * ratio`` down to ``rho`` (``n_stages + 1`` runs).
    n_steps : int, default=75
        Langevin steps of each stage.

    Returns
    -------
    Exploration
    """
    t0 = time.perf_counter()
    rng = check_random_state(random_state)
    rho = float(region.rho)
    levels = exploration_levels(rho, ratio, n_stages)
    seeds = rng.randint(np.iinfo(np.int32).max, size=len(levels))
    stage_sampler = clone(sampler).set_params(
        explore=None, n_chains=int(n_chains), n_steps=int(n_steps),
        n_warm_steps=int(n_steps), warm_share=1.0,
        n_polish_steps=min(int(sampler.n_polish_steps), 200))
    warm, done, last, evaluations = None, [], None, 0
    for level, seed in zip(levels, seeds, strict=True):
        stage = region.at_level(level)
        try:
            last = stage_sampler.set_params(random_state=int(seed)).sample(
                stage, stop_on_counterexample=False,
                warm_start=None if warm is None else warm)
        except (UnboundedLevelSetError, NonFiniteValueError):
            # a larger level may leave the domain where f and V are finite, or be
            # unbounded: that stage says nothing, the next (smaller) one starts afresh
            last = None
            continue
        done.append(level)
        evaluations += int(last.n_evaluations)
        warm = (last.states, level)
    if last is None or done[-1] != rho:
        dim = region.dim
        return Exploration(states=np.empty((0, dim)), rho=rho, max_value=-np.inf,
                           counterexample=None, levels=done,
                           time_s=time.perf_counter() - t0, n_evaluations=evaluations)
    return Exploration(states=last.states, rho=rho, max_value=float(last.max_observed),
                       counterexample=last.counterexample, levels=done,
                       time_s=time.perf_counter() - t0, n_evaluations=evaluations)
