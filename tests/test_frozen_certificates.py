"""Fixed-seed certificates of five reference problems, reproduced exactly.

The file ``data/frozen_certificates.json`` holds, for each problem, the certified
level, the stop reason and every level the fit tried (level, stage, status,
bounds, largest observed value, seed). A change to the code that moves any of
them changes the certificate users get for the same input and seed: it must be
deliberate (regenerate the file with ``python tests/test_frozen_certificates.py``
and say so in the changelog under "Changed certificates").

Floating-point reductions differ between processors and library builds, so the
comparison is exact on the processor and library versions that wrote the file,
and within a relative ``1e-6`` elsewhere (statuses and levels exact everywhere).
"""

import json
import math
import platform
import sys
from pathlib import Path

import numpy as np
import pytest
import torch

from roacert import ROACertifier
from roacert.ground_truth import (
    linear_quadratic_case,
    load_vdp_reference,
    separable_cubic_case,
)
from roacert.lyapunov import PolynomialLyapunov, QuadraticLyapunov
from roacert.systems import VanDerPol

DATA = Path(__file__).parent / "data" / "frozen_certificates.json"
FIELDS = ("rho", "stage", "status", "upper_bound", "upper_bound_chains", "max_observed",
          "seed")


def _vdp_quadratic():
    system = VanDerPol()
    return system, QuadraticLyapunov.from_linearization(system)


def _vdp_sos6():
    ref = load_vdp_reference()
    cand = next(c for c in ref["candidates"] if c["name"] == "sos_deg6")
    return VanDerPol(), PolynomialLyapunov.from_terms(cand["V_terms"], dim=2)


def _linear(n):
    case = linear_quadratic_case(n, random_state=0)
    return case.system, case.V


def _cubic(n):
    case = separable_cubic_case(n, random_state=0)
    return case.system, case.V


CASES = {
    "vdp_quadratic": _vdp_quadratic,
    "vdp_sos6": _vdp_sos6,
    "linear_10": lambda: _linear(10),
    "linear_100": lambda: _linear(100),
    "cubic_10": lambda: _cubic(10),
}

# the degree-6 candidate takes the autograd path (a minute on two cores) and the linear
# cases search 32 levels each (12 s): the default run keeps the two quick cases
SLOW = {"vdp_sos6", "linear_10", "linear_100"}


def _environment():
    cpu = ""
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                cpu = line.split(":", 1)[1].strip()
                break
    except OSError:
        cpu = platform.processor()
    return {"cpu": cpu, "torch": torch.__version__, "numpy": np.__version__,
            "threads": torch.get_num_threads()}


def certificate_of(name):
    """The fixed-seed fit of one reference problem, as plain values."""
    system, V = CASES[name]()
    cert = ROACertifier(random_state=0).fit(system, V)
    levels = []
    for res in cert.results_:
        row = {k: getattr(res, k) for k in FIELDS if k != "upper_bound_chains"}
        row["upper_bound_chains"] = res.upper_bound_chains
        levels.append({k: (float(v) if isinstance(v, float | np.floating) else v)
                       for k, v in row.items()})
    return {"certified_rho": float(cert.certified_rho_), "confirmed": bool(cert.confirmed_),
            "stopped_reason": cert.stopped_reason_, "levels": levels}


def _same(a, b, exact):
    if isinstance(a, float) and isinstance(b, float):
        if math.isnan(a) or math.isnan(b):
            return math.isnan(a) and math.isnan(b)
        if exact or math.isinf(a) or math.isinf(b):
            return a == b
        return math.isclose(a, b, rel_tol=1e-6, abs_tol=1e-12)
    return a == b


@pytest.fixture(scope="module")
def frozen():
    return json.loads(DATA.read_text())


@pytest.mark.parametrize("name", [pytest.param(n, marks=pytest.mark.slow) if n in SLOW else n
                                  for n in sorted(CASES)])
def test_certificate_is_reproduced(name, frozen):
    want = frozen["cases"][name]
    got = certificate_of(name)
    exact = frozen["environment"] == _environment()
    assert got["stopped_reason"] == want["stopped_reason"]
    assert got["confirmed"] == want["confirmed"]
    assert _same(got["certified_rho"], want["certified_rho"], exact)
    assert len(got["levels"]) == len(want["levels"])
    for k, (g, w) in enumerate(zip(got["levels"], want["levels"], strict=True)):
        for key in FIELDS:
            assert _same(g[key], w[key], exact), (name, k, key, g[key], w[key])


if __name__ == "__main__":  # regenerate the reference file
    out = {"environment": _environment(),
           "cases": {name: certificate_of(name) for name in sorted(CASES)}}
    DATA.write_text(json.dumps(out, indent=1) + "\n")
    print(f"wrote {DATA}", file=sys.stderr)
