"""LevelResult fields of a certified level."""

import numpy as np
from fast_settings import FAST_SAMPLER, fast_certifier


def test_certify_level_fields(vdp_quad):
    system, V = vdp_quad
    res = fast_certifier(random_state=0).certify_level(system, V, 1.0)
    assert res.status == "certified" and res.certified
    assert np.isfinite(res.upper_bound) and res.upper_bound < 0
    assert res.max_observed <= res.upper_bound
    assert res.counterexample is None
    rec = res.to_record()
    assert rec["status"] == "certified" and rec["n_chains"] == FAST_SAMPLER["n_chains"]
