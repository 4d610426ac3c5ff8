"""Run every gallery example headless (``MPLBACKEND=Agg``).

Each example must exit 0 and leave at least one figure open (the runner saves
them, so a figure that cannot be drawn fails too). The cheapest example (see
``FAST``) runs by default, in the test's process (no second import of torch and
roacert); the others are marked ``slow``, one subprocess each: run them with
``pytest -m slow tests/test_examples.py``.
"""

import os
import subprocess
import sys
from pathlib import Path

import pytest

EXAMPLES = Path(__file__).resolve().parent.parent / "examples"

# CPU seconds of each example measured on the 2-core development machine (process
# time), to decide the marks: tail diagnostics 5, high-dimensional 19 (N = 200), Dask 15,
# grid search 18, neural pendulum 32, Van der Pol 44. The cheapest runs by default;
# the others are `slow`.
FAST = {"plot_tail_diagnostics.py"}

# runs each example given (path, output folder, path, output folder, ...) in turn, in
# its own folder, and prints the number of figures it left open
RUNNER = r"""
import os, runpy, sys
import matplotlib
matplotlib.use("Agg")
import matplotlib.pyplot as plt
plt.show = lambda *a, **k: None
args = sys.argv[1:]
for path, out in zip(args[::2], args[1::2]):
    os.chdir(out)
    runpy.run_path(path, run_name="__main__")
    nums = plt.get_fignums()
    for i in nums:
        plt.figure(i).savefig(os.path.join(out, f"figure_{i}.png"), dpi=50)
    print(f"FIGURES {os.path.basename(path)}={len(nums)}", flush=True)
    plt.close("all")
"""


def _run_headless(paths, tmp_path):
    """Run the examples in one subprocess; check each one's exit and figures."""
    # this checkout's roacert, whatever is installed (the runner changes folder)
    path = os.pathsep.join(filter(None, [str(EXAMPLES.parent), os.environ.get("PYTHONPATH")]))
    env = dict(os.environ, MPLBACKEND="Agg", PYTHONPATH=path)
    args, outs = _runner_args(paths, tmp_path)
    proc = subprocess.run([sys.executable, "-c", RUNNER, *args],
                          capture_output=True, text=True, timeout=600, env=env)
    assert proc.returncode == 0, proc.stderr[-3000:]
    _check_figures(paths, outs, proc.stdout)


def _run_in_process(paths, tmp_path, monkeypatch, capsys):
    """The runner of :func:`_run_headless` in this process, then the same checks."""
    import matplotlib.pyplot as plt

    args, outs = _runner_args(paths, tmp_path)
    monkeypatch.chdir(tmp_path)  # the runner changes folder and stubs plt.show
    monkeypatch.setattr(plt, "show", plt.show)
    monkeypatch.setattr(sys, "argv", ["-c", *args])
    capsys.readouterr()
    try:
        exec(compile(RUNNER, "runner", "exec"), {"__name__": "__main__"})
    finally:
        plt.close("all")
    _check_figures(paths, outs, capsys.readouterr().out)


def _runner_args(paths, tmp_path):
    outs = [tmp_path / p.stem for p in paths]
    for out in outs:
        out.mkdir()
    return [str(a) for pair in zip(paths, outs, strict=True) for a in pair], outs


def _check_figures(paths, outs, stdout):
    for path, out in zip(paths, outs, strict=True):
        n_figures = int(stdout.split(f"FIGURES {path.name}=", 1)[1].split()[0])
        if "is not installed" in stdout:  # an optional dependency is missing
            continue
        assert n_figures >= 1, path.name
        assert len(list(out.glob("figure_*.png"))) == n_figures, path.name


def _slow_examples():
    return [pytest.param(p, id=p.stem, marks=pytest.mark.slow)
            for p in sorted(EXAMPLES.glob("plot_*.py")) if p.name not in FAST]


def test_gallery_is_not_empty():
    names = {p.name for p in EXAMPLES.glob("plot_*.py")}
    assert {"plot_van_der_pol.py", "plot_tail_diagnostics.py", "plot_high_dimensional.py",
            "plot_pipeline_grid_search.py", "plot_neural_pendulum.py",
            "plot_dask_cluster.py"} <= names


@pytest.mark.parametrize("path", sorted(EXAMPLES.glob("plot_*.py")), ids=lambda p: p.stem)
def test_gallery_script_header(path):
    """sphinx-gallery form: a docstring whose title is underlined with '='."""
    text = path.read_text()
    assert text.startswith('"""\n')
    lines = text.splitlines()
    title, rule = lines[1], lines[2]
    assert title.strip() and set(rule) == {"="} and len(rule) >= len(title)
    assert "# %%" in text


def test_cheap_example_runs_headless(tmp_path, monkeypatch, capsys):
    _run_in_process([EXAMPLES / name for name in sorted(FAST)], tmp_path, monkeypatch, capsys)


@pytest.mark.parametrize("path", _slow_examples())
def test_example_runs_headless(path, tmp_path):
    _run_headless([path], tmp_path)
