"""The environment header of every benchmark output: code version, libraries, machine, load."""

import datetime
import os
import platform
import subprocess
from pathlib import Path


def code_root():
    """The folder holding the ``roacert`` package that this process imports."""
    import roacert

    return Path(roacert.__file__).resolve().parent.parent


def bench_root():
    """The folder holding the ``benchmarks`` package that this process runs."""
    return Path(__file__).resolve().parent.parent


def _git(root, *args):
    try:
        out = subprocess.run(["git", "-C", str(root), *args], capture_output=True, text=True,
                             timeout=60)
    except (OSError, subprocess.SubprocessError):
        return None
    return out.stdout.strip() if out.returncode == 0 else None


def load_average():
    """The 1, 5 and 15 minute load averages, rounded, or ``None`` where there are none."""
    try:
        return [round(x, 2) for x in os.getloadavg()]
    except OSError:  # pragma: no cover - not on Linux
        return None


def load_text():
    """``"load 1.02 0.98 0.87"`` for the tables that print the load they ran under."""
    load = load_average()
    return "load " + (" ".join(f"{x:.2f}" for x in load) if load else "n/a")


def cpu_model():
    try:
        with open("/proc/cpuinfo") as fh:
            for line in fh:
                if line.startswith("model name"):
                    return line.split(":", 1)[1].strip()
    except OSError:  # pragma: no cover - not on Linux
        pass
    return platform.processor() or platform.machine()


def environment():
    """What a benchmark's figures depend on, as a JSON-able dict.

    The commit is that of the ``roacert`` tree this process imports (``dirty``: tracked
    files differ from it); the versions are those imported; the load is that at the call.
    """
    import numpy
    import scipy
    import torch

    import roacert

    root = code_root()
    status = _git(root, "status", "--porcelain", "--untracked-files=no")
    return dict(
        date=datetime.datetime.now(datetime.timezone.utc).strftime("%Y-%m-%d %H:%M UTC"),
        commit=_git(root, "rev-parse", "HEAD"),
        describe=_git(root, "describe", "--always", "--tags"),
        dirty=None if status is None else bool(status),
        roacert=roacert.__version__, python=platform.python_version(),
        torch=torch.__version__, numpy=numpy.__version__, scipy=scipy.__version__,
        cpu=cpu_model(), cores=os.cpu_count(), torch_threads=torch.get_num_threads(),
        load=load_average())


def format_header(env, suite, command):
    """The header lines (``#``-prefixed) of a suite's log."""
    if env["commit"] is None:
        code = "commit unknown (not a git checkout)"
    else:
        state = "dirty" if env["dirty"] else "clean"
        code = f"commit {env['describe']} ({env['commit']}), {state}"
    load = " ".join(f"{x:.2f}" for x in env["load"]) if env["load"] else "n/a"
    return "\n".join([
        f"# roacert benchmark {suite} | {env['date']}",
        f"# code: {code} | roacert {env['roacert']} | python {env['python']} | "
        f"torch {env['torch']} | numpy {env['numpy']} | scipy {env['scipy']}",
        f"# machine: {env['cpu']} | {env['cores']} cores | torch threads "
        f"{env['torch_threads']} | load at start {load}",
        f"# command: {command}",
    ])


def child_env(**extra):
    """``os.environ`` for a benchmark's own subprocess: the same ``roacert`` and
    ``benchmarks`` on its path, whatever its working folder."""
    paths = [str(code_root()), str(bench_root())]
    if os.environ.get("PYTHONPATH"):
        paths.append(os.environ["PYTHONPATH"])
    return dict(os.environ, PYTHONPATH=os.pathsep.join(dict.fromkeys(paths)), **extra)
