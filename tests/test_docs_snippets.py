"""The Python code in the README and the narrative docs runs, and prints what it says.

Every ``python`` block of ``README.md`` and of ``docs/*.rst`` is collected here (a
new block with no test fails :func:`test_every_block_is_run`). A block runs in a
temporary folder, the blocks of one file in one namespace, in order, as a reader
would paste them. Comments that state a value, such as ``cert.certified_rho_  #
2.2969``, are checked: a number to the digits written (``about`` included), a
boolean against the value, a quoted string against the first item of a tuple.
"""

import ast
import json
import re
from pathlib import Path

import matplotlib
import numpy as np
import pytest
import torch

ROOT = Path(__file__).resolve().parent.parent

# (file, index of the block in it): how each block is run
BLOCKS = {
    ("README.md", 0): "run",
    ("docs/getting_started.rst", 0): "run",
    ("docs/getting_started.rst", 1): "run",
    ("docs/getting_started.rst", 2): "cli",
    ("docs/user_guide.rst", 0): "run",
    ("docs/user_guide.rst", 1): "dask",
}


def python_blocks(path):
    """The ``python`` code blocks of a Markdown or reStructuredText file, in order."""
    text = (ROOT / path).read_text()
    if path.endswith(".md"):
        return re.findall(r"^```python\n(.*?)^```", text, flags=re.S | re.M)
    blocks = []
    lines = text.splitlines()
    for i, line in enumerate(lines):
        if line.strip() != ".. code-block:: python":
            continue
        body = []
        for nxt in lines[i + 1:]:
            if nxt.strip() and not nxt.startswith((" ", "\t")):
                break
            body.append(nxt)
        indent = min(len(b) - len(b.lstrip()) for b in body if b.strip())
        blocks.append("\n".join(b[indent:] for b in body).strip("\n") + "\n")
    return blocks


_LITERAL = re.compile(r"""^(?:about\s+)?(?P<lit>True|False|"[^"]*"|-?\d+\.?\d*(?:e-?\d+)?)""")


def claims(block):
    """``(expression, literal)`` for every line ``<expression>  # <literal> ...``."""
    found = []
    for line in block.splitlines():
        code, sep, comment = line.partition("#")
        if not sep or not code.strip():
            continue
        try:
            ast.parse(code.strip(), mode="eval")
        except SyntaxError:  # a statement, such as an assignment
            continue
        m = _LITERAL.match(comment.strip())
        if m:
            found.append((code.strip(), m.group("lit")))
    return found


def check_claim(value, literal):
    if isinstance(value, tuple):
        value = value[0]
    if literal in ("True", "False"):
        assert bool(np.all(np.asarray(value))) is (literal == "True")
    elif literal.startswith('"'):
        assert value == literal.strip('"')
    else:
        decimals = len(literal.split(".")[1]) if "." in literal else 0
        assert abs(float(value) - float(literal)) <= 0.5 * 10.0 ** -decimals + 1e-12, \
            (value, literal)


def test_claims_parser():
    block = ('x = 1  # one\n'
             'cert.certified_rho_   # 2.2969 (the exact level is 2.304478)\n'
             'res.status, res.x  # "rejected", a state\n'
             'f(y)   # True: inside\n'
             'cert.history_  # one row per level\n'
             'g()  # about 2.297; more\n')
    assert claims(block) == [("cert.certified_rho_", "2.2969"),
                             ("res.status, res.x", '"rejected"'), ("f(y)", "True"),
                             ("g()", "2.297")]
    check_claim(2.296875, "2.2969")
    check_claim(("rejected", None), '"rejected"')
    check_claim(np.array([True]), "True")
    with pytest.raises(AssertionError):
        check_claim(2.2958, "2.2969")
    with pytest.raises(AssertionError):
        check_claim(np.array([True, False]), "True")
    with pytest.raises(AssertionError):
        check_claim(("certified", None), '"rejected"')


def test_every_block_is_run():
    found = {(str(p.relative_to(ROOT)), i)
             for p in [ROOT / "README.md", *sorted((ROOT / "docs").glob("*.rst"))]
             for i in range(len(python_blocks(str(p.relative_to(ROOT)))))}
    assert found == set(BLOCKS)


def _run_file(path, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    namespace = {}
    for i, block in enumerate(python_blocks(path)):
        if BLOCKS[(path, i)] != "run":
            continue
        exec(compile(block, f"{path}[{i}]", "exec"), namespace)
        for expr, literal in claims(block):
            check_claim(eval(expr, namespace), literal)
    return namespace


def test_readme_minimal_example(tmp_path, monkeypatch):
    ns = _run_file("README.md", tmp_path, monkeypatch)
    res, V, system = ns["res"], ns["V"], ns["system"]
    # the comment's promise: a state with V <= 2.5 and Vdot >= 0
    x = torch.as_tensor(res.counterexample, dtype=torch.float64)[None]
    from roacert.lyapunov import lie_derivative

    v, vdot = lie_derivative(system, V, x)
    assert 0 < float(v) <= 2.5
    assert float(vdot) >= 0
    # "(the exact largest level is 2.304478)"
    from roacert.ground_truth import load_vdp_reference

    readme = (ROOT / "README.md").read_text()
    exact = float(re.search(r"exact largest level is ([\d.]+)", readme).group(1))
    assert exact == load_vdp_reference()["quadratic_from_linearisation"]["rho_star"]
    assert ns["cert"].certified_rho_ <= exact


def test_getting_started_python(tmp_path, monkeypatch):
    matplotlib.use("Agg")
    ns = _run_file("docs/getting_started.rst", tmp_path, monkeypatch)
    record = json.loads((tmp_path / "vdp.json").read_text())
    assert record["certified_rho"] == ns["cert"].certified_rho_
    assert ns["ax"].get_figure() is not None
    import matplotlib.pyplot as plt

    plt.close("all")


def test_getting_started_shell(tmp_path, monkeypatch, capsys):
    from roacert.cli import main

    block = python_blocks("docs/getting_started.rst")[2]
    assert block.startswith("# my_system.py")
    (tmp_path / "my_system.py").write_text(block)
    monkeypatch.chdir(tmp_path)
    # the command the page gives, with --json to stdout
    assert main(["certify", "my_system.py", "--json"]) == 0
    record = json.loads(capsys.readouterr().out)
    # -x + x^3 with V = |x|^2: Vdot = 2|x|^2 (|x|^2 ... ) < 0 exactly below the unit
    # circle's axis points, so the exact largest level is 1
    assert 0.9 < record["certified_rho"] <= 1.0


def test_user_guide_validation(tmp_path, monkeypatch):
    ns = _run_file("docs/user_guide.rst", tmp_path, monkeypatch)
    report = ns["report"]
    assert report.n_converged == report.n_simulated > 0
    assert report.multistart_max < 0


def test_user_guide_dask_logging():
    dask = pytest.importorskip("dask")
    block = python_blocks("docs/user_guide.rst")[1]
    before = dask.config.get("logging", default={})
    try:
        exec(compile(block, "docs/user_guide.rst[1]", "exec"), {})
        assert dask.config.get("logging")["distributed.worker.state_machine"] == "error"
    finally:
        dask.config.set({"logging": before})
