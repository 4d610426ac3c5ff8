"""Baselines that roacert is compared against: sum-of-squares (SOS) programs.

:mod:`roacert.baselines.sos` needs the optional extra ``roacert[sos]`` (cvxpy and
Clarabel); it is imported lazily, so ``import roacert.baselines`` always works.
"""

__all__ = ["sos"]


def __getattr__(name):
    if name == "sos":
        import importlib

        return importlib.import_module("roacert.baselines.sos")
    raise AttributeError(f"module 'roacert.baselines' has no attribute {name!r}")
