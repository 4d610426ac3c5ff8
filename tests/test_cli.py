"""The ``roacert`` command line: exit codes, JSON output, spec files, benchmarks."""

import json
import textwrap

import pytest

from roacert import cli

SPEC_OK = """
import numpy as np
from roacert.lyapunov import QuadraticLyapunov
from roacert.systems import ODESystem

# dx/dt = -x - x^3 with V = |x|^2: Vdot = -2|x|^2 - 2 sum x^4 < 0 at every level.
system = ODESystem(lambda x: -x - x**3, dim=2, name="cubic decay")
V = QuadraticLyapunov(np.eye(2))
rho_low = 0.5
rho_high = 2.0
"""

SPEC_BAD = """
import numpy as np
from roacert import BisectionSearch, ROACertifier
from roacert.lyapunov import QuadraticLyapunov
from roacert.systems import LinearSystem

# Hurwitz but strongly non-normal: |x|^2 grows along some directions at every level.
system = LinearSystem(np.array([[-1.0, 10.0], [0.0, -1.0]]))
V = QuadraticLyapunov(np.eye(2))
certifier = ROACertifier(search=BisectionSearch(max_expansions=2))
"""


def _spec(tmp_path, text, name="spec.py"):
    path = tmp_path / name
    path.write_text(textwrap.dedent(text))
    return str(path)


@pytest.mark.parametrize("argv", [
    [],
    ["frobnicate"],
    ["certify"],
    ["demo", "--confidence", "abc"],
    ["demo", "--confidence", "1.5"],
    ["demo", "--max-time", "-1"],
    ["demo", "--chains", "8"],
    ["demo", "--looks", "0"],
    ["demo", "--looks", "two"],
    ["benchmark", "nope"],
])
def test_usage_errors_exit_2(argv, capsys):
    assert cli.main(argv) == 2
    assert "error" in capsys.readouterr().err


def test_version_and_help_exit_0(capsys):
    assert cli.main(["--version"]) == 0
    assert "roacert" in capsys.readouterr().out
    assert cli.main(["certify", "--help"]) == 0
    assert "SPEC" in capsys.readouterr().out


def test_missing_spec_file_exits_2(tmp_path, capsys):
    assert cli.main(["certify", str(tmp_path / "absent.py")]) == 2
    assert "is not a file" in capsys.readouterr().err


@pytest.mark.parametrize("text, message", [
    ("system = None\n", "missing: V"),
    ("raise RuntimeError('boom')\n", "failed to run: RuntimeError: boom"),
    ("system = 1\nV = 2\n", "must be callables"),
])
def test_bad_spec_exits_2(tmp_path, capsys, text, message):
    assert cli.main(["certify", _spec(tmp_path, text), "--quiet"]) == 2
    assert message in capsys.readouterr().err


def test_cuda_device_without_cuda_exits_2(tmp_path, capsys):
    import torch

    if torch.cuda.is_available():
        pytest.skip("CUDA is available here")
    assert cli.main(["certify", _spec(tmp_path, SPEC_OK), "--device", "cuda"]) == 2
    assert "CUDA is not available" in capsys.readouterr().err


def test_certify_spec_json_exits_0(tmp_path, capsys):
    spec = _spec(tmp_path, SPEC_OK)
    out = tmp_path / "out"
    code = cli.main(["certify", spec, "--chains", "128", "--json", "--seed", "3",
                     "--confidence", "0.95", "--out", str(out)])
    captured = capsys.readouterr()
    assert code == 0
    record = json.loads(captured.out)  # stdout holds only the record
    assert record["certified_rho"] == pytest.approx(2.0)
    assert record["confidence"] == 0.95
    assert "[roacert]" in captured.err  # progress goes to stderr, on by default
    on_disk = json.loads((out / "spec_certificate.json").read_text())
    assert on_disk["certified_rho"] == record["certified_rho"]
    assert (out / "spec_roacert.png").is_file()


def test_certify_uncertifiable_spec_exits_1(tmp_path, capsys):
    spec = _spec(tmp_path, SPEC_BAD, "bad.py")
    code = cli.main(["certify", spec, "--chains", "128", "--quiet", "--no-figure",
                     "--out", str(tmp_path)])
    captured = capsys.readouterr()
    assert code == 1
    assert "no level certified" in captured.out
    assert "counterexample" in captured.out
    assert captured.err == ""  # --quiet
    assert not (tmp_path / "bad_roacert.png").exists()


def test_max_time_reports_best_level(tmp_path, capsys):
    spec = _spec(tmp_path, SPEC_OK)
    code = cli.main(["certify", spec, "--chains", "128", "--max-time", "1e-6", "--json",
                     "--quiet", "--no-figure", "--out", str(tmp_path)])
    record = json.loads(capsys.readouterr().out)
    # the budget is spent at once: at most the first level ran, the search stopped early
    assert len(record["history"]) <= 1
    assert "max_time" in record["stopped_reason"]
    assert code == (0 if record["certified_rho"] > 0 else 1)


def test_demo_runs(tmp_path, capsys):
    code = cli.main(["demo", "--chains", "128", "--quiet", "--out", str(tmp_path)])
    out = capsys.readouterr().out
    assert code == 0
    assert "certified level rho" in out
    assert (tmp_path / "roacert_demo_vdp.png").is_file()
    assert (tmp_path / "roacert_demo_vdp.json").is_file()


def test_benchmark_missing_script_exits_2(tmp_path, monkeypatch, capsys):
    monkeypatch.setattr(cli, "_find_benchmarks", lambda: tmp_path)
    assert cli.main(["benchmark", "coverage"]) == 2
    assert "benchmarks/coverage.py" in capsys.readouterr().err


def test_benchmark_runs_script_with_arguments(tmp_path, monkeypatch):
    (tmp_path / "scalability.py").write_text(
        "import sys\nopen(sys.argv[1], 'w').write(' '.join(sys.argv[2:]))\n"
        "sys.exit(3)\n")
    monkeypatch.setattr(cli, "_find_benchmarks", lambda: tmp_path)
    target = tmp_path / "args.txt"
    code = cli.main(["benchmark", "scalability", str(target), "--n", "10"])
    assert code == 3  # the script's own exit code
    assert target.read_text() == "--n 10"


def test_looks_and_warm_start_options_reach_the_certifier():
    import argparse

    args = argparse.Namespace(seed=1, quiet=True, confidence=None, max_time=None, looks=3,
                              warm_start=True, device=None, chains=None)
    cert = cli._build_certifier(args)
    assert cert.looks == 3 and cert.warm_start is True
    args.looks, args.warm_start = None, False
    cert = cli._build_certifier(args)
    assert cert.looks == "auto" and cert.warm_start is False
