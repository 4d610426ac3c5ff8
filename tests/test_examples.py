"""Run every gallery example headless in a subprocess (``MPLBACKEND=Agg``).

Each example must exit 0 and leave at least one figure open (the runner saves
them, so a figure that cannot be drawn fails too). All but the two cheapest
examples are marked ``slow`` (see ``FAST``): run them with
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
# grid search 18, neural pendulum 32, Van der Pol 44. The two cheapest run by
# default; the others are `slow`.
FAST = {"plot_tail_diagnostics.py", "plot_high_dimensional.py"}

RUNNER = r"""
import os, runpy, sys
import matplotlib
matplotlib.use("Agg")
import matplotlib.pyplot as plt
plt.show = lambda *a, **k: None
path, out = sys.argv[1], sys.argv[2]
os.chdir(out)
runpy.run_path(path, run_name="__main__")
nums = plt.get_fignums()
for i in nums:
    plt.figure(i).savefig(os.path.join(out, f"figure_{i}.png"), dpi=50)
print(f"FIGURES={len(nums)}")
"""


def _examples():
    paths = sorted(EXAMPLES.glob("plot_*.py"))
    return [pytest.param(p, id=p.stem,
                         marks=() if p.name in FAST else pytest.mark.slow) for p in paths]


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


@pytest.mark.parametrize("path", _examples())
def test_example_runs_headless(path, tmp_path):
    env = dict(os.environ, MPLBACKEND="Agg")
    proc = subprocess.run([sys.executable, "-c", RUNNER, str(path), str(tmp_path)],
                          capture_output=True, text=True, timeout=600, env=env)
    assert proc.returncode == 0, proc.stderr[-3000:]
    n_figures = int(proc.stdout.rsplit("FIGURES=", 1)[1])
    if "is not installed" in proc.stdout:  # an optional dependency is missing
        return
    assert n_figures >= 1
    assert len(list(tmp_path.glob("figure_*.png"))) == n_figures
