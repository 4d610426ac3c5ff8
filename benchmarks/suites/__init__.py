"""The benchmark suites: ``python -m benchmarks list`` prints them.

Each suite module has a docstring (its first line is the suite's description),
``add_arguments(parser)`` for its options, an optional ``QUICK`` dict of the option
values ``--quick`` uses where the command line leaves the default, and ``run(args)``.
"""

import importlib

SUITES = ("tightness", "scalability", "coverage", "audit", "throughput", "neural_roa",
          "derivatives", "plants")


def load(name):
    """The module of suite ``name``."""
    if name not in SUITES:
        raise KeyError(name)
    return importlib.import_module(f"benchmarks.suites.{name}")
