"""Certificates as records: to_dict / to_json / load_certificate / from_record, fingerprints."""

import json

import numpy as np
import pytest
import torch

from roacert import (
    BisectionSearch,
    LangevinSampler,
    ROACertifier,
    fingerprint,
    load_certificate,
)
from roacert.lyapunov import QuadraticLyapunov
from roacert.systems import LinearSystem, ODESystem, VanDerPol

FAST = dict(n_chains=256, n_steps=150, n_polish_steps=100)


@pytest.fixture(scope="module")
def fitted():
    system = VanDerPol()
    V = QuadraticLyapunov.from_linearization(system)
    cert = ROACertifier(sampler=LangevinSampler(**FAST), search=BisectionSearch(rtol=0.05),
                        confidence=0.999, random_state=7).fit(system, V)
    return system, V, cert


def _strip(history):
    # JSON text, so that NaN compares equal to NaN
    return json.dumps([{k: v for k, v in row.items() if k != "time_s"} for row in history],
                      sort_keys=True)


def test_record_is_complete_json(fitted, tmp_path):
    system, V, cert = fitted
    path = tmp_path / "cert.json"
    text = cert.to_json(path)
    rec = json.loads(text)
    assert rec == json.loads(path.read_text())
    assert rec["kind"] == "roacert.certificate"
    assert rec["certified_rho"] == cert.certified_rho_
    assert rec["confidence"] == 0.999
    assert rec["confirmed"] is True and rec["stopped_reason"] == "converged"
    assert len(rec["history"]) == len(cert.history_)
    c = rec["certificate"]
    assert c["status"] == "certified" and c["upper_bound"] < 0
    assert c["tail"]["bound_method"] in ("profile", "order_statistic")
    assert c["evidence"]["n_chains"] == FAST["n_chains"]
    env = rec["environment"]
    for key in ("roacert", "torch", "numpy", "scipy", "sklearn", "device"):
        assert key in env
    assert rec["params"]["params"]["sampler"]["params"]["n_chains"] == FAST["n_chains"]
    assert rec["system"]["fingerprint"] == fingerprint(system)
    assert rec["candidate"]["fingerprint"] == fingerprint(V)
    rejected = [h for h in rec["history"] if h["status"] == "rejected"]
    assert rejected and len(rejected[0]["counterexample"]) == 2


def test_record_reproduces_bit_for_bit(fitted, tmp_path):
    system, V, cert = fitted
    path = tmp_path / "cert.json"
    cert.to_json(path)
    rec = load_certificate(path)
    again = ROACertifier.from_record(rec).fit(system, V)
    assert again.get_params(deep=True).keys() == cert.get_params(deep=True).keys()
    assert _strip(again.to_dict()["history"]) == _strip(rec["history"])
    assert again.certified_rho_ == rec["certified_rho"]
    # JSON text works as well as a path
    assert ROACertifier.from_record(path.read_text()).random_state == 7


def test_load_certificate_rejects_foreign_json(tmp_path):
    path = tmp_path / "x.json"
    path.write_text(json.dumps({"a": 1}))
    with pytest.raises(ValueError, match="not a roacert certificate"):
        load_certificate(path)


def test_random_state_instance_is_flagged_unreproducible():
    system = LinearSystem([[-1.0, 0.5], [0.0, -2.0]])
    V = QuadraticLyapunov.from_linearization(system)
    cert = ROACertifier(sampler=LangevinSampler(**FAST),
                        search=BisectionSearch(rho_low=0.5, rho_high=1.0),
                        random_state=np.random.RandomState(0)).fit(system, V)
    rec = cert.to_dict()
    with pytest.raises(ValueError, match="cannot be reproduced"):
        ROACertifier.from_record(rec)


def test_fingerprint_tracks_parameters():
    a = LinearSystem([[-1.0, 0.0], [0.0, -2.0]])
    b = LinearSystem([[-1.0, 0.0], [0.0, -2.0]])
    c = LinearSystem([[-1.0, 0.0], [0.0, -2.5]])
    assert fingerprint(a) == fingerprint(b) != fingerprint(c)
    def damped(k):
        return ODESystem(lambda x: -k * x, dim=2)

    # the same code with another closure value is another system
    assert fingerprint(damped(2.0)) == fingerprint(damped(2.0)) != fingerprint(damped(3.0))
    net1 = torch.nn.Linear(2, 2)
    net2 = torch.nn.Linear(2, 2)
    with torch.no_grad():
        net2.weight.copy_(net1.weight)
        net2.bias.copy_(net1.bias)
    assert fingerprint(net1) == fingerprint(net2)
    with torch.no_grad():
        net2.bias += 1.0
    assert fingerprint(net1) != fingerprint(net2)
    assert len(fingerprint(net1)) == 64


def test_level_result_keeps_its_block_maxima(fitted):
    _, _, cert = fitted
    res = cert.certificate_
    assert res.maxima is not None and res.maxima.shape == (res.tail["n_blocks"],)
    assert res.maxima.max() <= res.max_observed
    assert res.upper_bound >= res.maxima.max()
    rejected = next(r for r in cert.results_ if r.status == "rejected")
    assert rejected.maxima is None
