"""The ``roacert`` command line: exit codes, JSON output, spec files."""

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
    ["demo", "--kappa", "-0.1"],
    ["demo", "--kappa", "nan"],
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


def test_looks_and_warm_start_options_reach_the_certifier():
    import argparse

    args = argparse.Namespace(seed=1, quiet=True, confidence=None, max_time=None, looks=3,
                              warm_start=True, device=None, chains=None)
    cert = cli._build_certifier(args)
    assert cert.looks == 3 and cert.warm_start is True
    args.looks, args.warm_start = None, False
    cert = cli._build_certifier(args)
    assert cert.looks == "auto" and cert.warm_start is False


def test_kappa_option_reaches_the_certifier_and_only_when_given():
    from roacert import ROACertifier

    args = cli.build_parser().parse_args(["demo", "--kappa", "0.25"])
    assert cli._build_certifier(args).kappa == 0.25
    args = cli.build_parser().parse_args(["demo"])
    assert cli._build_certifier(args, ROACertifier(kappa=0.5)).kappa == 0.5


SPEC_KEEPS_CERTIFIER = """
import numpy as np
from roacert import BisectionSearch, ROACertifier
from roacert.lyapunov import QuadraticLyapunov
from roacert.systems import ODESystem

system = ODESystem(lambda x: -x - x**3, dim=2, name="cubic decay")
V = QuadraticLyapunov(np.eye(2))
certifier = ROACertifier(search=BisectionSearch(rho_low=0.5, rtol=0.05), random_state=7)
rho_high = 2.0
"""

SPEC_WRONG_DIM_V = """
import numpy as np
from roacert.lyapunov import QuadraticLyapunov
from roacert.systems import ODESystem

system = ODESystem(lambda x: -x - x**3, dim=2)
V = QuadraticLyapunov(np.eye(3))  # a 3-D candidate for a 2-D system
"""

SPEC_NAN_V = """
import torch
from roacert.systems import ODESystem

system = ODESystem(lambda x: -x - x**3, dim=2)

def V(x):  # 0 at the origin, NaN everywhere else
    r = (x**2).sum(dim=-1)
    return torch.where(r > 0, torch.nan, r)
"""

SPEC_FLOAT32_MODULE = """
import numpy as np
import torch
from roacert.lyapunov import QuadraticLyapunov

class Net(torch.nn.Module):
    dim = 2

    def __init__(self):
        super().__init__()
        self.lin = torch.nn.Linear(2, 2, bias=False)  # float32 weights

    def forward(self, x):
        return self.lin(x)

system = Net()
V = QuadraticLyapunov(np.eye(2))
"""

SPEC_RAISES_FAR = """
import numpy as np
from roacert.lyapunov import QuadraticLyapunov
from roacert.systems import ODESystem

def f(x):  # fine at the origin and its probes, raises where the chains go
    if bool((x.abs() > 0.5).any()):
        raise RuntimeError("f is undefined beyond 0.5")
    return -x - x**3

system = ODESystem(f, dim=2)
V = QuadraticLyapunov(np.eye(2))
"""


def _one_error_line(err):
    lines = err.strip().splitlines()
    assert len(lines) == 1, err
    assert lines[0].startswith("roacert: error: ")
    assert "Traceback" not in err
    return lines[0]


@pytest.mark.parametrize("text, message", [
    (SPEC_WRONG_DIM_V, "RuntimeError: mat1 and mat2 shapes cannot be multiplied"),
    (SPEC_NAN_V, "NonFiniteValueError: V returned"),
    (SPEC_FLOAT32_MODULE, "RuntimeError: expected m1 and m2 to have the same dtype"),
], ids=["wrong-dim-V", "nan-V", "float32-module"])
def test_input_errors_in_system_or_v_exit_2_with_one_line(tmp_path, capsys, monkeypatch,
                                                          text, message):
    monkeypatch.delenv("ROACERT_DEBUG", raising=False)
    code = cli.main(["certify", _spec(tmp_path, text), "--chains", "128", "--confidence",
                     "0.9", "--quiet", "--no-figure", "--out", str(tmp_path)])
    assert code == 2
    assert message in _one_error_line(capsys.readouterr().err)


def _certify_with_a_fit_raising(exc, tmp_path, capsys, monkeypatch):
    """The one error line of ``roacert certify`` when ``ROACertifier.fit`` raises ``exc``."""
    from roacert import ROACertifier

    def fit(self, system, V):  # not the spec's code: not blamed on the input
        raise exc

    monkeypatch.delenv("ROACERT_DEBUG", raising=False)
    monkeypatch.setattr(ROACertifier, "fit", fit)
    code = cli.main(["certify", _spec(tmp_path, SPEC_OK), "--quiet", "--out", str(tmp_path)])
    assert code == 2
    return _one_error_line(capsys.readouterr().err)


def test_roacert_error_from_the_fit_exits_2(tmp_path, capsys, monkeypatch):
    from roacert.exceptions import NonFiniteValueError

    line = _certify_with_a_fit_raising(NonFiniteValueError("f is NaN at x = [0.5 0.5]"),
                                       tmp_path, capsys, monkeypatch)
    assert line == "roacert: error: NonFiniteValueError: f is NaN at x = [0.5 0.5]"


def test_unexpected_error_exits_2_named_as_unexpected(tmp_path, capsys, monkeypatch):
    line = _certify_with_a_fit_raising(RuntimeError("internal boom"), tmp_path, capsys,
                                       monkeypatch)
    assert "RuntimeError: internal boom" in line
    assert "unexpected" in line and "system or V" not in line


def test_error_inside_the_specs_system_during_sampling_exits_2(tmp_path, capsys,
                                                               monkeypatch):
    monkeypatch.delenv("ROACERT_DEBUG", raising=False)
    code = cli.main(["certify", _spec(tmp_path, SPEC_RAISES_FAR), "--chains", "128",
                     "--confidence", "0.9", "--quiet", "--no-figure", "--out", str(tmp_path)])
    assert code == 2
    line = _one_error_line(capsys.readouterr().err)
    assert "evaluating the spec's system or V failed: RuntimeError: f is undefined" in line


@pytest.mark.parametrize("how", ["flag", "env"])
def test_debug_prints_the_traceback(tmp_path, capsys, monkeypatch, how):
    argv = ["certify", _spec(tmp_path, SPEC_RAISES_FAR), "--chains", "128", "--confidence",
            "0.9", "--quiet", "--no-figure", "--out", str(tmp_path)]
    if how == "flag":
        monkeypatch.delenv("ROACERT_DEBUG", raising=False)
        argv.append("--debug")
    else:
        monkeypatch.setenv("ROACERT_DEBUG", "1")
    assert cli.main(argv) == 2
    err = capsys.readouterr().err
    assert "Traceback" in err and 'raise RuntimeError("f is undefined' in err
    last = err.strip().splitlines()[-1]
    assert last.startswith("roacert: error: ") and "f is undefined beyond 0.5" in last


def test_certify_keeps_the_spec_certifiers_parameters(tmp_path, capsys):
    spec = _spec(tmp_path, SPEC_KEEPS_CERTIFIER)
    argv = ["certify", spec, "--chains", "128", "--confidence", "0.9", "--json", "--quiet",
            "--no-figure", "--out", str(tmp_path)]
    assert cli.main(argv) == 0
    params = json.loads(capsys.readouterr().out)["params"]["params"]
    assert params["random_state"] == 7  # --seed not given: the spec's own
    search = params["search"]["params"]
    assert (search["rho_low"], search["rho_high"], search["rtol"]) == (0.5, 2.0, 0.05)
    assert params["sampler"]["params"]["n_chains"] == 128
    assert cli.main(argv + ["--seed", "3"]) == 0  # a given --seed overrides
    assert json.loads(capsys.readouterr().out)["params"]["params"]["random_state"] == 3


def test_seed_default_is_the_spec_certifiers_else_0():
    from roacert import BisectionSearch, ROACertifier

    args = cli.build_parser().parse_args(["demo"])
    assert args.seed is None
    assert cli._build_certifier(args).random_state == 0  # demo: seed 0 as before
    base = ROACertifier(random_state=7, warm_start=True, confidence=0.95,
                        search=BisectionSearch(rho_high=3.0))
    cert = cli._build_certifier(args, base, rho_low=0.25)
    assert cert.random_state == 7 and cert.warm_start is True and cert.confidence == 0.95
    assert (cert.search.rho_low, cert.search.rho_high) == (0.25, 3.0)
    assert cli._build_certifier(args, ROACertifier()).random_state == 0
    args.seed = 5
    assert cli._build_certifier(args, base).random_state == 5


def test_warm_start_help_is_complete(capsys):
    assert cli.main(["certify", "--help"]) == 0
    text = " ".join(capsys.readouterr().out.split())
    assert "from the previous level's states (ROACertifier(warm_start=True))" in text


def test_check_says_whether_a_record_is_about_the_spec(tmp_path, capsys):
    spec = _spec(tmp_path, SPEC_OK)
    out = tmp_path / "out"
    assert cli.main(["certify", spec, "--chains", "128", "--seed", "3", "--quiet",
                     "--no-figure", "--out", str(out)]) == 0
    record = str(out / "spec_certificate.json")
    capsys.readouterr()
    assert cli.main(["check", record, spec]) == 0
    lines = capsys.readouterr().out.splitlines()
    assert "fingerprints match" in lines[0] and "rho = 2 at confidence 0.99" in lines[1]
    # the same file with another system: the certificate is not about it
    other = _spec(tmp_path, SPEC_OK.replace("-x - x**3", "-x - 0.5 * x**3"), "other.py")
    assert cli.main(["check", record, other]) == 2
    err = capsys.readouterr().err
    assert err.startswith("roacert: error: ValueError: the record's system fingerprint")
    assert err.count("\n") == 1
    assert cli.main(["check", str(tmp_path / "missing.json"), spec]) == 2
    assert "is not a file" in capsys.readouterr().err
    # the arguments swapped: said so, not "not valid JSON"
    assert cli.main(["check", spec, record]) == 2
    assert "the order is `roacert check RECORD SPEC`" in capsys.readouterr().err


def test_json_stdout_is_only_the_record_when_the_spec_prints(tmp_path, capsys):
    spec = _spec(tmp_path, 'print("building the spec")\n' + textwrap.dedent(SPEC_OK))
    code = cli.main(["certify", spec, "--chains", "128", "--json", "--seed", "3",
                     "--confidence", "0.95", "--out", str(tmp_path / "out")])
    captured = capsys.readouterr()
    assert code == 0
    assert json.loads(captured.out)["certified_rho"] > 0  # would fail on the printed line
    assert "building the spec" in captured.err


def test_a_figure_that_fails_leaves_the_certificate_and_its_exit_code(tmp_path, capsys):
    # V fails on batches larger than the fit's, as the figure's grid is
    spec = _spec(tmp_path, SPEC_OK + textwrap.dedent("""
        _V = V
        def V(x):
            if x.shape[0] > 20000:
                raise RuntimeError("V handles batches up to 20000 rows")
            return _V(x)
        V.dim = 2
    """))
    out = tmp_path / "out"
    code = cli.main(["certify", spec, "--chains", "128", "--seed", "3", "--confidence",
                     "0.95", "--out", str(out)])
    captured = capsys.readouterr()
    assert code == 0
    assert "warning: the figure could not be drawn" in captured.err
    assert "20000 rows" in captured.err
    assert "certified level rho" in captured.out and "figure:" not in captured.out
    assert json.loads((out / "spec_certificate.json").read_text())["certified_rho"] > 0


@pytest.mark.parametrize("value, ok", [("np.float32(0.5)", True), ("np.int64(1)", True),
                                       ("True", False), ("float('inf')", False),
                                       ("float('nan')", False), ("-1.0", False)])
def test_spec_brackets_are_any_positive_finite_real(tmp_path, capsys, value, ok):
    spec = _spec(tmp_path, SPEC_OK + f"\nrho_low = {value}\n")
    if ok:
        assert cli._load_spec(spec)["rho_low"] > 0
    else:
        with pytest.raises(cli.CLIError, match="rho_low.*positive number"):
            cli._load_spec(spec)
