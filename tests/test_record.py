"""Certificates as records: to_dict / to_json / load_certificate / from_record, fingerprints."""

import json
import os
import runpy
import subprocess
import sys
import textwrap

import numpy as np
import pytest
import torch
from fast_settings import FAST_SAMPLER

from roacert import (
    BisectionSearch,
    LangevinSampler,
    ROACertifier,
    check_certificate,
    fingerprint,
    load_certificate,
)
from roacert.lyapunov import QuadraticLyapunov
from roacert.systems import LinearSystem, ODESystem, VanDerPol


@pytest.fixture(scope="module")
def fitted():
    system = VanDerPol()
    V = QuadraticLyapunov.from_linearization(system)
    cert = ROACertifier(sampler=LangevinSampler(**FAST_SAMPLER), search=BisectionSearch(rtol=0.05),
                        confidence=0.999, random_state=7).fit(system, V)
    return system, V, cert


def _strip(history):
    # JSON text, so that NaN compares equal to NaN
    return json.dumps([{k: v for k, v in row.items() if k != "time_s"} for row in history],
                      sort_keys=True)


def _module(source, ns=None):
    """Run ``source`` as a module (as a CLI spec file is run); its namespace."""
    ns = {"__name__": "__roacert_spec__"} if ns is None else ns
    exec(textwrap.dedent(source), ns)
    return ns


_SPEC = """
import numpy as np
import torch
from torch.nn.functional import silu

from roacert.lyapunov import QuadraticLyapunov
from roacert.systems import ODESystem

MU = {mu}
GAIN = np.array([1.0, 2.0])

def power(x, n):
    return x if n == 1 else x * power(x, n - 1)

def f(x, mode="cubic"):
    g = torch.as_tensor(GAIN, dtype=x.dtype)
    linear = torch.stack([x[:, i] * g[i] for i in range(x.shape[1])], 1)
    nonlinear = MU * power(x, 3) if mode in {{"cubic", "poly", "p3"}} else silu(x)
    return -linear + nonlinear

system = ODESystem(f, dim=2)
V = QuadraticLyapunov.from_linearization(system)
"""

_PRINT_FINGERPRINTS = """
import runpy, sys
from roacert import fingerprint
print(hash("cubic"))
for spec in sys.argv[1:]:
    ns = runpy.run_path(spec, run_name="__roacert_spec__")
    print(fingerprint(ns["system"]), fingerprint(ns["V"]))
"""


_USER_CODE = """
import functools
import torch

@functools.lru_cache
def gain():
    return {g}

def f(x):
    return -gain() * x

class System:
    dim = 2

    def __call__(self, x):
        return -{g} * x

class Net(torch.nn.Module):
    def forward(self, x):
        return {g} * x.pow(2).sum(1)
"""


def _user_namespace(g):
    ns = {"__name__": "user_spec"}
    exec(_USER_CODE.format(g=g), ns)
    return ns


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
    assert c["evidence"]["n_chains"] == FAST_SAMPLER["n_chains"]
    env = rec["environment"]
    for key in ("roacert", "torch", "numpy", "scipy", "sklearn", "device"):
        assert key in env
    assert rec["params"]["params"]["sampler"]["params"]["n_chains"] == FAST_SAMPLER["n_chains"]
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


def test_corrupted_records_get_clear_errors(tmp_path):
    base = {"kind": "roacert.certificate", "format": 1}
    for bad, match in (({**base, "format": "1"}, "format must be a number"),
                       ({**base, "format": None}, "format must be a number"),
                       ({**base, "format": 99, "params": {}}, "newer than"),
                       (dict(base), "no 'params'")):
        with pytest.raises(ValueError, match=match):
            ROACertifier.from_record(bad)  # a dict goes through the same checks
        with pytest.raises(ValueError, match=match):
            load_certificate(json.dumps(bad))
    path = tmp_path / "cut.json"
    path.write_text('{"kind": "roacert.certificate", "format": 1, "par')
    with pytest.raises(ValueError, match="cut.json.*not valid JSON"):
        load_certificate(path)
    with pytest.raises(FileNotFoundError):
        load_certificate(tmp_path / "missing.json")


def test_fingerprint_of_a_large_polynomial_does_not_change_when_it_is_evaluated():
    # 400 terms in 200 dimensions: the evaluation caches index tensors per device,
    # which must not enter the fingerprint (before: the record of a fit did not
    # match a fresh copy of the same candidate)
    from roacert.lyapunov import PolynomialLyapunov

    def make():
        E = np.vstack([2 * np.eye(200, dtype=int), 4 * np.eye(200, dtype=int)])
        return PolynomialLyapunov(E, np.r_[np.ones(200), 0.1 * np.ones(200)])

    V = make()
    before = fingerprint(V)
    V(torch.ones(2, 200, dtype=torch.float64))
    assert fingerprint(V) == before == fingerprint(make())


def test_random_state_instance_is_flagged_unreproducible():
    system = LinearSystem([[-1.0, 0.5], [0.0, -2.0]])
    V = QuadraticLyapunov.from_linearization(system)
    cert = ROACertifier(sampler=LangevinSampler(**FAST_SAMPLER),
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


def test_fingerprint_tracks_global_numbers():
    ns = _module("""
        mu = 1.0
        def f(x):
            return -x + mu * x**3
    """)
    before = fingerprint(ODESystem(ns["f"], dim=2))
    assert fingerprint(ODESystem(ns["f"], dim=2)) == before
    ns["mu"] = 2.0
    assert fingerprint(ODESystem(ns["f"], dim=2)) != before
    ns["mu"] = 1.0
    assert fingerprint(ODESystem(ns["f"], dim=2)) == before


def test_fingerprint_tracks_global_helper_function():
    ns = _module("""
        def helper(x):
            return x**3
        def f(x):
            return -x + helper(x)
    """)
    before = fingerprint(ODESystem(ns["f"], dim=2))
    _module("""
        def helper(x):
            return 2 * x**3
    """, ns)
    assert fingerprint(ODESystem(ns["f"], dim=2)) != before
    _module("""
        def helper(x):
            return x**3
    """, ns)
    assert fingerprint(ODESystem(ns["f"], dim=2)) == before


def test_fingerprint_tracks_global_array_changed_in_place():
    ns = _module("""
        import numpy as np
        import torch
        A = np.array([[-1.0, 0.5], [0.0, -2.0]])
        def f(x):
            return x @ torch.as_tensor(A, dtype=x.dtype).T
    """)
    before = fingerprint(ODESystem(ns["f"], dim=2))
    ns["A"][0, 1] = 0.75
    assert fingerprint(ODESystem(ns["f"], dim=2)) != before


def test_fingerprint_tracks_called_names_defaults_and_bound_objects():
    sin = _module("import torch\ndef f(x):\n    return torch.sin(x)\n")
    cos = _module("import torch\ndef f(x):\n    return torch.cos(x)\n")
    assert fingerprint(sin["f"]) != fingerprint(cos["f"])
    k2 = _module("def f(x, k=2.0):\n    return -k * x\n")
    k3 = _module("def f(x, k=3.0):\n    return -k * x\n")
    assert fingerprint(k2["f"]) != fingerprint(k3["f"])
    a, b = LinearSystem([[-1.0, 0.0], [0.0, -2.0]]), LinearSystem([[-1.0, 0.0], [0.0, -3.0]])
    assert fingerprint(ODESystem(a.__call__, dim=2)) != fingerprint(ODESystem(b.__call__, dim=2))


def test_fingerprint_terminates_on_recursive_globals():
    ns = _module("""
        scale = 1.0
        def power(x, n):
            return x if n == 1 else scale * x * power(x, n - 1)
        def is_even(n):
            return True if n == 0 else is_odd(n - 1)
        def is_odd(n):
            return False if n == 0 else is_even(n - 1)
        def f(x):
            return -x + power(x, 3) if is_even(2) else -x
    """)
    before = fingerprint(ODESystem(ns["f"], dim=2))
    assert fingerprint(ODESystem(ns["f"], dim=2)) == before
    assert fingerprint(ns["is_even"]) != fingerprint(ns["is_odd"])
    ns["scale"] = 0.5  # read only by the recursive function
    assert fingerprint(ODESystem(ns["f"], dim=2)) != before


def test_fingerprint_same_in_separate_processes(tmp_path):
    spec = tmp_path / "spec.py"
    spec.write_text(_SPEC.format(mu=0.5))
    other = tmp_path / "other.py"
    other.write_text(_SPEC.format(mu=0.25))
    here = [[fingerprint(ns["system"]), fingerprint(ns["V"])]
            for ns in (runpy.run_path(str(p), run_name="__roacert_spec__")
                       for p in (spec, other))]
    # another process with another string-hash seed: the frozenset constant's order
    # changes (checked: the child's hash of a string differs from this process's)
    seed = "1" if os.environ.get("PYTHONHASHSEED") != "1" else "2"
    out = subprocess.run([sys.executable, "-c", _PRINT_FINGERPRINTS, str(spec)],
                         env=dict(os.environ, PYTHONHASHSEED=seed), capture_output=True,
                         text=True, check=True, timeout=120)
    lines = out.stdout.splitlines()
    assert int(lines[0]) != hash("cubic")
    assert len(here[0]) == 2 and lines[1].split() == here[0]
    assert here[1][0] != here[0][0]


def test_level_result_keeps_its_block_maxima(fitted):
    _, _, cert = fitted
    res = cert.certificate_
    assert res.maxima is not None and res.maxima.shape == (res.tail["n_blocks"],)
    assert res.maxima.max() <= res.max_observed
    assert res.upper_bound >= res.maxima.max()
    rejected = next(r for r in cert.results_ if r.status == "rejected")
    assert rejected.maxima is None


def test_a_certificate_is_applied_only_to_its_own_problem(fitted, tmp_path):
    system, V, cert = fitted
    path = tmp_path / "cert.json"
    cert.to_json(path)
    assert check_certificate(path, system, V) == cert.certified_rho_
    assert check_certificate(cert.to_dict(), VanDerPol(), QuadraticLyapunov(V.P.copy())) == \
        cert.certified_rho_  # equal objects, equal fingerprints
    with pytest.raises(ValueError, match="candidate fingerprint .* differs"):
        check_certificate(path, system, QuadraticLyapunov(2 * V.P))
    with pytest.raises(ValueError, match="system fingerprint .* differs"):
        check_certificate(path, VanDerPol(mu=1.5), V)
    record = cert.to_dict()
    record["candidate"] = {"repr": "?", "fingerprint": None, "error": "fingerprint failed"}
    with pytest.raises(ValueError, match="no fingerprint of its candidate"):
        check_certificate(record, system, V)


def test_fingerprint_depends_on_the_shape_of_a_tensor():
    """K02 (_record.py:141, the tensor's shape left out of the hash).

    A (2, 3) and a (3, 2) weight with the same elements in memory order are
    different systems; with equal fingerprints check_certificate would apply one's
    certificate to the other.
    """
    w = torch.arange(6.0, dtype=torch.float64)
    assert fingerprint(w.reshape(2, 3)) != fingerprint(w.reshape(3, 2))
    assert fingerprint(w.reshape(2, 3)) != fingerprint(w)
    assert fingerprint(w.reshape(2, 3)) == fingerprint(w.reshape(2, 3).clone())

    class Net:
        def __init__(self, W):
            self.W = W

    assert fingerprint(Net(w.reshape(2, 3))) != fingerprint(Net(w.reshape(3, 2)))


def test_fingerprint_does_not_depend_on_dict_insertion_order():
    """K03 (_record.py:156, dict keys hashed in insertion order).

    The documented rule is an order that does not depend on the process; a dict
    built by iterating over a set of strings has a per-process insertion order,
    and an object whose attributes were set in another order is the same object.
    """
    assert fingerprint({"a": 1.0, "b": 2.0}) == fingerprint({"b": 2.0, "a": 1.0})

    class Params:
        pass

    p, q = Params(), Params()
    p.mu, p.k = 1.0, 2.0
    q.k, q.mu = 2.0, 1.0
    assert fingerprint(p) == fingerprint(q)


# ------------------------------------------ fingerprints of format 2
def test_fingerprint_leaves_out_declared_caches():
    system = VanDerPol()
    before = fingerprint(system)
    system.limit_cycle(50)  # fills VanDerPol._cycle, which mu determines
    assert fingerprint(system) == before == fingerprint(VanDerPol())
    assert fingerprint(VanDerPol(mu=1.5)) != before


def test_fingerprint_sees_submodules_and_their_attributes():
    torch.manual_seed(0)
    nets = [torch.nn.Sequential(torch.nn.Linear(2, 3), act, torch.nn.Linear(3, 1))
            for act in (torch.nn.Tanh(), torch.nn.Softplus(beta=5), torch.nn.Softplus(beta=4))]
    for net in nets[1:]:
        net.load_state_dict(nets[0].state_dict())  # same parameters, other functions
    prints = {fingerprint(net) for net in nets}
    assert len(prints) == 3
    assert fingerprint(nets[0]) != fingerprint(nets[0].double())  # dtype of the weights


def test_fingerprint_hashes_the_code_of_user_classes_and_wrapped_functions():
    one, three, again = _user_namespace(1.0), _user_namespace(3.0), _user_namespace(1.0)
    for name, make in (("f", lambda ns: ns["f"]), ("System", lambda ns: ns["System"]()),
                       ("Net", lambda ns: ns["Net"]())):
        assert fingerprint(make(one)) != fingerprint(make(three)), name
        assert fingerprint(make(one)) == fingerprint(make(again)), name


@pytest.mark.parametrize("a, b", [
    (torch.tensor([1 + 1j]), torch.tensor([1 + 2j])),
    (torch.tensor([2 ** 53]), torch.tensor([2 ** 53 + 1])),
    (torch.tensor([True]), torch.tensor([1.0])),
    (torch.tensor([1.0]), torch.tensor([1.0], dtype=torch.float64)),
])
def test_fingerprint_hashes_a_tensors_dtype_and_bytes(a, b):
    assert fingerprint(a) != fingerprint(b)
    assert fingerprint(a) == fingerprint(a.clone())


def test_records_of_format_1_are_not_matched(fitted):
    system, V, cert = fitted
    record = cert.to_dict()
    assert record["format"] == 2
    assert check_certificate(record, system, V) == cert.certified_rho_
    with pytest.raises(ValueError, match="format 1: its fingerprints follow older rules"):
        check_certificate({**record, "format": 1}, system, V)


def test_records_need_a_level_and_a_finite_format(fitted):
    record = fitted[2].to_dict()
    for bad, match in (({k: v for k, v in record.items() if k != "certified_rho"},
                        "certified_rho"),
                       ({**record, "certified_rho": float("nan")}, "certified_rho"),
                       ({**record, "certified_rho": True}, "certified_rho"),
                       ({**record, "format": float("nan")}, "format must be a number"),
                       ({**record, "format": -1}, "format must be a number")):
        with pytest.raises(ValueError, match=match):
            load_certificate(json.dumps(bad))
