"""Drake's ``RegionOfAttraction`` as a second baseline, run in a subprocess.

``pydrake`` (``pip install drake``) certifies the largest sublevel set of a fixed
polynomial candidate by its own SOS program (Mosek if licensed, else an open
solver). It can abort the whole process on some candidates, so every call runs
in a fresh Python subprocess with a timeout; a crash or a timeout is returned
as a result with a reason, never raised.
"""

from __future__ import annotations

import json
import subprocess
import sys
import time

from roacert.baselines.sos import candidate_polynomial, vector_field_polynomial

__all__ = ["drake_available", "drake_level"]

_SCRIPT = r"""
import json, sys, time
data = json.loads(sys.stdin.read())
t0 = time.perf_counter()
from pydrake.all import (RegionOfAttraction, RegionOfAttractionOptions,
                         SymbolicVectorSystem, Variable)
t_import = time.perf_counter() - t0
n = data["dim"]
x = [Variable(f"x{i}") for i in range(n)]

def poly(terms):
    out = 0
    for e, c in terms:
        m = c
        for xi, k in zip(x, e):
            if k:
                m = m * xi ** k
        out = out + m
    return out

f = [poly(comp) for comp in data["f"]]
V = poly(data["v"])
system = SymbolicVectorSystem(state=x, dynamics=f)
context = system.CreateDefaultContext()
opts = RegionOfAttractionOptions()
opts.lyapunov_candidate = V
opts.state_variables = x
t1 = time.perf_counter()
Vn = RegionOfAttraction(system=system, context=context, options=opts)
solve = time.perf_counter() - t1
# Drake returns V / rho; read rho = V(p) / Vn(p) at a point p != 0.
p = {xi: 0.3 + 0.1 * i for i, xi in enumerate(x)}
rho = float(V.Evaluate(p)) / float(Vn.Evaluate(p))
print(json.dumps({"rho": rho, "solve_time": solve, "import_time": t_import}))
"""


def drake_available(timeout=120):
    """Whether ``pydrake`` imports, in a subprocess.

    Parameters
    ----------
    timeout : float, default=120

    Returns
    -------
    ok : bool
    reason : str
        Empty when ``ok``; else the last line of the error.
    """
    try:
        out = subprocess.run([sys.executable, "-c", "import pydrake.all"], capture_output=True,
                             text=True, timeout=timeout)
    except subprocess.TimeoutExpired:
        return False, f"import pydrake timed out after {timeout} s"
    if out.returncode != 0:
        lines = (out.stderr or out.stdout).strip().splitlines()
        return False, lines[-1] if lines else f"exit code {out.returncode}"
    return True, ""


def drake_level(system, V, timeout=600, dim=None):
    """Largest level of a fixed candidate certified by Drake's ``RegionOfAttraction``.

    Parameters
    ----------
    system : VanDerPol, LinearSystem, SeparableCubic or list of dict
        See :func:`roacert.baselines.sos.vector_field_polynomial`.
    V : candidate
        See :func:`roacert.baselines.sos.candidate_polynomial`.
    timeout : float, default=600
        Seconds before the subprocess is killed.
    dim : int, default=None
        For a dict ``V`` with string keys.

    Returns
    -------
    result : dict
        ``ok`` (bool), ``rho`` (float or nan), ``solve_time`` (seconds inside
        ``RegionOfAttraction``), ``wall_time`` (of the subprocess, import
        included) and ``reason`` (why it failed; empty when ``ok``).
    """
    f = vector_field_polynomial(system)
    v = candidate_polynomial(V, dim=len(f) if dim is None else dim)
    payload = json.dumps({
        "dim": len(f),
        "f": [[[[int(k) for k in e], float(c)] for e, c in comp.items()] for comp in f],
        "v": [[[int(k) for k in e], float(c)] for e, c in v.items()],
    })
    t0 = time.perf_counter()
    nan = float("nan")
    try:
        out = subprocess.run([sys.executable, "-c", _SCRIPT], input=payload,
                             capture_output=True, text=True, timeout=timeout)
    except subprocess.TimeoutExpired:
        return dict(ok=False, rho=nan, solve_time=nan, wall_time=time.perf_counter() - t0,
                    reason=f"timed out after {timeout} s")
    wall = time.perf_counter() - t0
    if out.returncode != 0:
        lines = (out.stderr or out.stdout).strip().splitlines()
        reason = lines[-1] if lines else f"exit code {out.returncode}"
        if out.returncode < 0:
            reason = f"process killed by signal {-out.returncode}: {reason}"
        return dict(ok=False, rho=nan, solve_time=nan, wall_time=wall, reason=reason[:300])
    res = json.loads(out.stdout.strip().splitlines()[-1])
    return dict(ok=True, rho=float(res["rho"]), solve_time=float(res["solve_time"]),
                wall_time=wall, reason="")
