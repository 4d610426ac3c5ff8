"""The command line of the benchmark suite.

Usage::

    python -m benchmarks list                          # the suites
    python -m benchmarks SUITE [--quick] [options]     # run one (SUITE --help: its options)
    python -m benchmarks ab REF_A REF_B SUITE [--quick] [--repeats N] [options]

A run prints its tables and writes, under ``--out`` (default ``benchmarks/output``),
``SUITE.log`` (the environment header and everything printed), ``SUITE.metrics.jsonl``
(the header, then one figure a line) and the suite's own files (tables, figures).
"""

import argparse
import os
import shlex
import sys

from benchmarks import _metrics
from benchmarks._env import environment, format_header
from benchmarks.suites import SUITES, load

DEFAULT_OUT = os.path.join(os.path.dirname(os.path.abspath(__file__)), "output")


class _Tee:
    """Everything written to ``sys.stdout`` also goes to a file."""

    def __init__(self, path):
        self.path = path

    def __enter__(self):
        self._file = open(self.path, "w")
        self._stdout = sys.stdout
        sys.stdout = self
        return self

    def write(self, text):
        self._stdout.write(text)
        self._file.write(text)
        return len(text)

    def flush(self):
        self._stdout.flush()
        self._file.flush()

    def __exit__(self, *exc):
        sys.stdout = self._stdout
        self._file.close()


def description(module):
    return (module.__doc__ or "").strip().splitlines()[0]


def suite_parser(name):
    """``(module, parser)`` of suite ``name``: the runner's options and the suite's."""
    mod = load(name)
    ap = argparse.ArgumentParser(prog=f"python -m benchmarks {name}",
                                 description=mod.__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    run = ap.add_argument_group("runner options (every suite)")
    run.add_argument("--quick", action="store_true",
                     help="small settings, a minute or two (options given explicitly win)")
    run.add_argument("--out", default=DEFAULT_OUT,
                     help="folder of the log, the metrics and the suite's files "
                          "(default: benchmarks/output)")
    run.add_argument("--tag", default="", help="suffix of the output file names")
    run.add_argument("--threads", type=int, default=None, help="torch.set_num_threads")
    mod.add_arguments(ap)
    return mod, ap


def apply_quick(parser, args, quick):
    """Replace every option still at its default by its ``--quick`` value."""
    for key, value in quick.items():
        if getattr(args, key) == parser.get_default(key):
            setattr(args, key, value)


def run_suite(name, argv):
    mod, ap = suite_parser(name)
    args = ap.parse_args(argv)
    if args.quick:
        apply_quick(ap, args, getattr(mod, "QUICK", {}))
    if args.threads:
        import torch

        torch.set_num_threads(args.threads)
    args.out = os.path.abspath(args.out)
    os.makedirs(args.out, exist_ok=True)
    base = os.path.join(args.out, name + args.tag)
    env = environment()
    command = shlex.join(["python", "-m", "benchmarks", name, *argv])
    env.update(suite=name, command=command)
    with _Tee(base + ".log"):
        _metrics.open_sink(base + ".metrics.jsonl", env)
        try:
            print(format_header(env, name, command), flush=True)
            mod.run(args)
        finally:
            _metrics.close_sink()
    return 0


USAGE = __doc__.split("Usage::", 1)[1].rstrip()


def main(argv=None):
    argv = list(sys.argv[1:] if argv is None else argv)
    if not argv or argv[0] in ("-h", "--help"):
        print("usage:" + USAGE)
        return 0 if argv else 2
    command, rest = argv[0], argv[1:]
    if command == "list":
        for name in SUITES:
            print(f"{name:<12} {description(load(name))}")
        return 0
    if command == "ab":
        from benchmarks._ab import main as ab_main

        return ab_main(rest)
    if command not in SUITES:
        print(f"unknown suite {command!r}; choose from: list, ab, {', '.join(SUITES)}",
              file=sys.stderr)
        return 2
    return run_suite(command, rest)
