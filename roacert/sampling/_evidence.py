"""Evidence that the chains covered the region: distinct maxima, unseen mass, tail shape."""

from __future__ import annotations

import math

import numpy as np

__all__ = ["coverage_evidence", "saturation_reasons"]

# Thresholds of the human-readable warning (see `coverage_evidence`).
MIN_CHAINS = 100
# the order-statistic bound reads the top k block maxima (default_k: 10 from 100
# blocks up): with fewer chains at the highest maximum it covers only if their values
# are concentrated; this threshold applies when the number of blocks is not known
MIN_TOP_HITS = 10
MAX_UNSEEN_MASS = 0.1


def _cluster_by_value(values, tol):
    """Group sorted-descending ``values`` into runs whose successive gaps are <= ``tol``."""
    gaps = -np.diff(values)
    starts = np.concatenate([[0], np.nonzero(gaps > tol)[0] + 1, [values.size]])
    return starts[:-1], np.diff(starts)


def _pot_shape(values):
    """Shape of the restricted GPD fit of the raw values' top excesses, or nan."""
    from roacert.tail._bounds import _degenerate_reason
    from roacert.tail._pot import default_n_exceedances, gpd_fit

    values = values[np.isfinite(values)]
    if values.size < 11:
        return math.nan, 0
    k = default_n_exceedances(values.size)
    top = np.sort(values)[::-1][: k + 1]
    if _degenerate_reason(top) is not None:
        return math.nan, k
    return float(gpd_fit(values, k).shape), k


def coverage_evidence(sample, manifold_dim, rel_tol=1e-3, delta=1e-4, fitted_shape=None,
                      n_blocks=None):
    """Summarise how well independent chains covered the region.

    Parameters
    ----------
    sample : SampleResult
        Output of :meth:`LangevinSampler.sample`; ``local_maxima`` (each chain's
        polished best value) and ``values`` (each chain's dithered result) are read.
    manifold_dim : int
        Dimension ``d`` of the searched set.
    rel_tol : float, default=1e-3
        Two chains reached the same local maximum when their polished values differ
        by at most ``rel_tol`` times the spread of the monitored quantity over the
        start points (``sample.diagnostics["q_scale"]``).
    delta : float, default=1e-4
        Error probability of the distribution-free ``escape_mass``.
    fitted_shape : float, default=None
        Shape ``xi`` of the GEV fitted to the block maxima, when known (e.g.
        ``GEVTailEstimator.shape_``); reported as ``xi_fitted`` and compared with
        the theory like ``xi_pot``.
    n_blocks : int, default=None
        Number of block maxima behind ``fitted_shape`` (for its rough standard
        error); default ``n_chains // 8``.

    Returns
    -------
    evidence : dict
        ``n_chains``: number of independent chains (each contributes one value).
        ``n_distinct_maxima``: distinct local maxima found, the chains' polished
        values clustered by height (chains in basins of equal height are one
        cluster: for the bound only the height matters).
        ``top_hits``: chains that reached the highest maximum.
        ``hits``, ``heights``: chains per maximum and its height, highest first
        (at most 20).
        ``n_singletons``: maxima found by exactly one chain.
        ``unseen_mass``: Good-Turing estimate of the probability that a new chain
        ends at a maximum no chain found, ``n_singletons / n_chains`` (Good 1953).
        ``escape_mass``: distribution-free: with probability ``1 - delta`` a new
        independent chain ends above the best value found with probability at most
        ``ln(1/delta) / n_chains``.
        ``xi_theory``: ``-2/d``, the shape for a non-degenerate maximum inside a
        ``d``-dimensional set; ``xi_theory_boundary``: ``-2/(d+1)``, on its smooth
        boundary (de Haan 1981); the structural exponent of the order-statistic
        bound, ``(d+1)/2``, is conservative when the true shape is at most
        ``xi_theory_boundary``.
        ``xi_pot``: shape of the restricted (``[-1, 0]``) GPD fit of the top
        ``n_exceedances_pot`` raw chain values, ``nan`` when they are degenerate.
        ``xi_fitted``: ``fitted_shape`` or ``nan``.
        ``stopped_early``: sampling stopped at a counterexample.
        ``q_scale``: the spread of the monitored quantity over the start points.
        ``warning``: a sentence when the evidence is thin, else ``""``.

    Notes
    -----
    None of this proves that the chains found the global maximum: a thin region
    no chain visits leaves no trace in any of these numbers. They only flag the
    visible symptoms of poor coverage. The warning is raised when there are fewer
    than 100 chains, fewer chains at the highest maximum than the ``k`` block maxima
    the default bound reads (``default_k(n_blocks)``: 10 from 100 blocks; 10 when
    ``n_blocks`` is not given), a Good-Turing unseen mass above
    0.1, start rays where ``V`` is not increasing (not star-shaped), or a fitted
    shape clearly above ``-2/(d+1)`` (by more than ``2 / sqrt(k)``, a rough
    standard error with ``k`` the number of values fitted): a tail heavier than a
    smooth non-degenerate maximum gives, for which the structural tail exponent is
    not conservative.
    """
    d = max(int(manifold_dim), 1)
    values = np.sort(np.asarray(sample.local_maxima, dtype=float))[::-1]
    values = values[~np.isnan(values)]
    n = values.size
    tol = rel_tol * max(float(sample.diagnostics.get("q_scale", 0.0)), 1e-300)
    first, hits = _cluster_by_value(values, tol) if n else (np.array([], int), np.array([], int))
    singletons = int(np.sum(hits == 1))
    stopped = sample.counterexample is not None
    xi_pot, k_pot = _pot_shape(np.asarray(sample.values, dtype=float))
    evidence = {
        "n_chains": int(n),
        "n_distinct_maxima": int(hits.size),
        "top_hits": int(hits[0]) if hits.size else 0,
        "hits": hits[:20].tolist(),
        "heights": values[first[:20]].tolist(),
        "n_singletons": singletons,
        "unseen_mass": singletons / n if n else 1.0,
        "escape_mass": float(np.log(1.0 / delta) / n) if n else 1.0,
        "xi_theory": -2.0 / d,
        "xi_theory_boundary": -2.0 / (d + 1),
        "xi_pot": xi_pot,
        "n_exceedances_pot": int(k_pot),
        "xi_fitted": math.nan if fitted_shape is None else float(fitted_shape),
        "stopped_early": bool(stopped),
        "q_scale": float(sample.diagnostics.get("q_scale", math.nan)),
    }
    warnings = []
    if stopped:
        warnings.append(
            "sampling stopped at a counterexample: the chains were not run to the end, "
            "so the numbers above do not describe coverage")
    else:
        if n < MIN_CHAINS:
            warnings.append(f"only {n} independent chain(s) (< {MIN_CHAINS})")
        # the default bound reads default_k(n_blocks) block maxima (10 from 100 blocks)
        from roacert.tail._bounds import default_k

        k_top = default_k(n_blocks) if n_blocks else MIN_TOP_HITS
        if evidence["top_hits"] < k_top:
            warnings.append(
                f"only {evidence['top_hits']} chain(s) reached the highest maximum (fewer "
                f"than the {k_top} block maxima the bound reads: it covers only if "
                "their values are concentrated at it)")
        if evidence["unseen_mass"] > MAX_UNSEEN_MASS:
            warnings.append(
                f"Good-Turing unseen mass {evidence['unseen_mass']:.2f} > "
                f"{MAX_UNSEEN_MASS}: many maxima were found once, more may be unseen")
        for name, xi, k in (("GPD (raw values)", xi_pot, k_pot),
                            ("GEV (block maxima)", evidence["xi_fitted"],
                             n_blocks or max(n // 8, 1))):
            if np.isfinite(xi) and xi - 2.0 / math.sqrt(max(k, 1)) > -2.0 / (d + 1):
                warnings.append(
                    f"fitted {name} shape {xi:.2f} is above the theoretical "
                    f"-2/(d+1) = {-2.0 / (d + 1):.2f}: the tail is heavier than a smooth "
                    "maximum gives and the structural tail exponent may not be "
                    "conservative")
    if sample.diagnostics.get("n_non_star_rays", 0):
        warnings.append(
            f"{sample.diagnostics['n_non_star_rays']} start ray(s) where V is not increasing "
            "up to the level: the sublevel set may not be star-shaped")
    evidence["warning"] = "; ".join(warnings)
    return evidence


def saturation_reasons(evidence, explore_max, max_observed, q_scale, rel_tol=1e-3,
                       n_blocks=None):
    """Why a certified level's chains may not have saturated its landscape.

    Read when the level was explored (``LangevinSampler(explore=...)``): each
    reason makes the level test spend another round, and the level inconclusive
    after the last.

    Parameters
    ----------
    evidence : dict
        :func:`coverage_evidence` of the certification chains.
    explore_max : float
        Largest value the exploration observed at the level.
    max_observed : float
        Largest value the certification chains observed.
    q_scale : float
        Spread of the monitored quantity over the start points.
    rel_tol : float, default=1e-3
        An exploration value above ``max_observed`` by more than ``rel_tol *
        q_scale`` is a higher basin than any certification chain found.
    n_blocks : int, default=None
        Number of block maxima the bound reads (for the ``k`` of the top hits).

    Returns
    -------
    reasons : list of str
        Empty when the evidence is saturated: the exploration found nothing above
        the certification chains, at least ``k`` chains reached the highest maximum
        (``k`` the block maxima the default bound reads) and the Good-Turing unseen
        mass is at most ``MAX_UNSEEN_MASS``.
    """
    from roacert.tail._bounds import default_k

    reasons = []
    tol = rel_tol * max(float(q_scale), 1e-300) if np.isfinite(q_scale) else 0.0
    if np.isfinite(explore_max) and explore_max > max_observed + tol:
        reasons.append(
            f"the exploration reached {explore_max:.6g}, above every certification "
            f"chain's value (largest {max_observed:.6g}): the chains did not saturate "
            "the top basin")
    k_top = default_k(n_blocks) if n_blocks else MIN_TOP_HITS
    if evidence.get("top_hits", 0) < k_top:
        reasons.append(f"only {evidence.get('top_hits', 0)} chain(s) reached the highest "
                       f"maximum (fewer than {k_top})")
    if evidence.get("unseen_mass", 1.0) > MAX_UNSEEN_MASS:
        reasons.append(f"Good-Turing unseen mass {evidence.get('unseen_mass', 1.0):.2f} > "
                       f"{MAX_UNSEEN_MASS}: new maxima are still being found")
    return reasons
