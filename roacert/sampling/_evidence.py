"""Evidence that the chains covered the region: distinct maxima and unseen mass."""

from __future__ import annotations

import numpy as np

__all__ = ["coverage_evidence"]


def coverage_evidence(sample, manifold_dim, rel_tol=1e-3, delta=1e-4):
    """Summarise how well independent chains covered the region.

    Chains' best values (``sample.local_maxima``) are grouped into distinct local
    maxima by value: two
    chains belong to the same maximum when their values differ by less than
    ``rel_tol`` times the spread of the monitored quantity over the start points.

    Parameters
    ----------
    sample : SampleResult
    manifold_dim : int
        Dimension ``d`` of the searched set.
    rel_tol : float, default=1e-3
    delta : float, default=1e-4
        Error probability of the distribution-free statement below.

    Returns
    -------
    evidence : dict
        ``n_chains``; ``n_distinct_maxima``; ``top_hits`` (chains that reached the
        highest maximum); ``hits`` (chains per maximum, highest first, at most 20);
        ``unseen_mass`` (Good-Turing estimate of the probability that a new chain
        ends at a maximum no chain found: the share of maxima found by exactly one
        chain); ``escape_mass`` (distribution-free: with probability
        ``1 - delta`` a new independent chain ends above the best value found
        with probability at most ``ln(1/delta) / n_chains``); ``xi_theory``
        (``-2/d``, the shape expected for raw Langevin samples near a
        non-degenerate maximum); ``warning`` (a sentence, or ``""``).
    """
    values = np.sort(np.asarray(sample.local_maxima, dtype=float))[::-1]
    n = values.size
    tol = rel_tol * max(float(sample.diagnostics.get("q_scale", 0.0)), 1e-300)
    gaps = -np.diff(values)
    starts = np.concatenate([[0], np.nonzero(gaps > tol)[0] + 1, [n]])
    hits = np.diff(starts)
    singletons = int(np.sum(hits == 1))
    evidence = {
        "n_chains": int(n),
        "n_distinct_maxima": int(hits.size),
        "top_hits": int(hits[0]) if hits.size else 0,
        "hits": hits[:20].tolist(),
        "unseen_mass": singletons / n if n else 1.0,
        "escape_mass": float(np.log(1.0 / delta) / n) if n else 1.0,
        "xi_theory": -2.0 / max(manifold_dim, 1),
    }
    warnings = []
    if evidence["top_hits"] < 5:
        warnings.append(f"only {evidence['top_hits']} chain(s) reached the highest maximum")
    if evidence["unseen_mass"] > 0.1:
        warnings.append(
            f"Good-Turing unseen mass {evidence['unseen_mass']:.2f} > 0.1: many maxima were "
            "found once, more may be unseen")
    if sample.diagnostics.get("n_non_star_rays", 0):
        warnings.append(
            f"{sample.diagnostics['n_non_star_rays']} start ray(s) where V is not increasing "
            "up to the level: the sublevel set may not be star-shaped")
    evidence["warning"] = "; ".join(warnings)
    return evidence
