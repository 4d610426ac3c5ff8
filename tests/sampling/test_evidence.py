"""Sampler-coverage evidence: clusters, hits, Good-Turing unseen mass, shapes, warnings."""

import math

import numpy as np
import pytest

from roacert.sampling import SampleResult
from roacert.sampling._evidence import coverage_evidence


def _sample(local_maxima, values=None, counterexample=None, q_scale=1.0, non_star=0):
    lm = np.asarray(local_maxima, dtype=float)
    v = lm.copy() if values is None else np.asarray(values, dtype=float)
    return SampleResult(values=v, local_maxima=lm, states=np.zeros((lm.size, 2)),
                        max_observed=float(np.max(v)), argmax_state=np.zeros(2),
                        counterexample=counterexample, n_steps_run=1,
                        n_evaluations=lm.size,
                        diagnostics={"q_scale": q_scale, "n_non_star_rays": non_star})


def _dithered(lm, d, seed, scale=1e-4):
    # Gaussian dither around a non-degenerate maximum: gap ~ chi2_d, xi = -2/d.
    rng = np.random.default_rng(seed)
    return lm - scale * rng.chisquare(d, size=lm.size)


def test_clusters_hits_and_heights():
    rng = np.random.default_rng(0)
    heights = np.array([0.0, -0.5, -1.0])
    lm = rng.choice(heights, p=[0.2, 0.3, 0.5], size=1000)
    lm = lm + 1e-7 * rng.standard_normal(lm.size)  # polishing noise << rel_tol
    ev = coverage_evidence(_sample(lm, _dithered(lm, 2, 1)), manifold_dim=2)
    assert ev["n_chains"] == 1000
    assert ev["n_distinct_maxima"] == 3
    assert ev["hits"] == [int(np.sum(lm > -0.25)), int(np.sum((lm < -0.25) & (lm > -0.75))),
                          int(np.sum(lm < -0.75))]
    np.testing.assert_allclose(ev["heights"], heights, atol=1e-6)
    assert ev["top_hits"] == ev["hits"][0]
    assert ev["n_singletons"] == 0 and ev["unseen_mass"] == 0.0
    assert ev["warning"] == ""
    assert math.isclose(ev["escape_mass"], math.log(1e4) / 1000)


def test_good_turing_unseen_mass_is_share_of_singletons():
    # 200 chains: 150 at the top, 50 at distinct lower maxima found once each.
    lm = np.r_[np.zeros(150), -np.arange(1.0, 51.0)]
    ev = coverage_evidence(_sample(lm, _dithered(lm, 2, 2)), manifold_dim=2)
    assert ev["n_distinct_maxima"] == 51 and ev["n_singletons"] == 50
    assert ev["unseen_mass"] == 50 / 200
    assert "Good-Turing" in ev["warning"]


def test_theoretical_shapes_and_fitted_pot_shape():
    lm = np.zeros(2000)
    for d in (2, 4):
        ev = coverage_evidence(_sample(lm, _dithered(lm, d, d)), manifold_dim=d)
        assert ev["xi_theory"] == -2.0 / d and ev["xi_theory_boundary"] == -2.0 / (d + 1)
        # chi2_d gaps: P(gap < e) ~ e^(d/2), xi = -2/d (restricted to >= -1)
        assert abs(ev["xi_pot"] - max(-2.0 / d, -1.0)) < 0.25
        assert "heavier" not in ev["warning"]
    ev = coverage_evidence(_sample(lm, _dithered(lm, 2, 5)), manifold_dim=2,
                           fitted_shape=-0.1, n_blocks=250)
    assert ev["xi_fitted"] == -0.1
    assert "heavier" in ev["warning"]  # -0.1 - 2/sqrt(250) > -2/3


@pytest.mark.parametrize("lm, values, kwargs, word", [
    (np.zeros(50), None, {}, "only 50 independent chain"),
    (np.r_[0.0, 0.0, -np.ones(500)], None, {}, "only 2 chain(s) reached"),
    (np.zeros(500), None, {"counterexample": np.ones(2)}, "counterexample"),
    (np.zeros(500), None, {"non_star": 3}, "star-shaped"),
])
def test_thin_evidence_warns(lm, values, kwargs, word):
    ev = coverage_evidence(_sample(lm, values, **kwargs), manifold_dim=2)
    assert word in ev["warning"]
    assert ev["stopped_early"] == ("counterexample" in kwargs)


def test_all_scalar_keys_are_flat():
    # history_ copies the scalar keys; they must be plain Python scalars or strings.
    lm = np.zeros(300)
    ev = coverage_evidence(_sample(lm, _dithered(lm, 3, 0)), manifold_dim=3)
    for key, value in ev.items():
        if key in ("hits", "heights"):
            assert isinstance(value, list)
        else:
            assert isinstance(value, (int, float, bool, str)), key


def test_certifier_records_evidence():
    from roacert import LangevinSampler, ROACertifier
    from roacert.ground_truth import separable_cubic_case

    case = separable_cubic_case(2, random_state=0)
    res = ROACertifier(sampler=LangevinSampler(n_chains=256, n_steps=50,
                                               n_polish_steps=100),
                       random_state=0).certify_level(case.system, case.V,
                                                     0.5 * case.rho_star)
    for key in ("n_chains", "n_distinct_maxima", "top_hits", "hits", "unseen_mass",
                "xi_theory", "xi_theory_boundary", "xi_pot", "warning"):
        assert key in res.evidence
    assert res.evidence["n_chains"] == 256
    assert sum(res.evidence["hits"]) <= 256




def test_fitted_shape_warns_only_when_clearly_above_the_theory():
    """E04 (_evidence.py:147, xi - 2/sqrt(k) -> xi + 2/sqrt(k)).

    The warning is for a fitted shape above -2/(d+1) by more than 2/sqrt(k): the
    theoretical shape itself, with k = 128 block maxima, must not warn; a shape
    of 0 (0.67 above, 0.18 tolerance) must.
    """
    rng = np.random.default_rng(0)
    lm = np.concatenate([np.full(900, -1.0), -2.0 - rng.random(124)])
    sample = _sample(lm, values=lm - 1e-6 * rng.random(lm.size))
    d = 2
    theory = -2.0 / (d + 1)
    ok = coverage_evidence(sample, d, fitted_shape=theory, n_blocks=128)
    assert "GEV (block maxima)" not in ok["warning"], ok["warning"]
    heavy = coverage_evidence(sample, d, fitted_shape=0.0, n_blocks=128)
    assert "GEV (block maxima)" in heavy["warning"]
