"""Fast test-only settings: fewer chains and steps where a test needs a fit or a sample,
not the statistics of the defaults. One table, imported by the test modules."""

import torch

from roacert import BisectionSearch, LangevinSampler, ROACertifier
from roacert._region import Region, preconditioner

# a certifier fit that certifies the easy problems of the tests
FAST_SAMPLER = dict(n_chains=256, n_steps=100, n_polish_steps=100)
# the smaller fit behind the figures
FAST_FIGURE_SAMPLER = dict(n_chains=96, n_steps=60, n_polish_steps=100)
# short chains for comparing two code paths of the sampler
FAST_STEPS = dict(n_steps=60, n_polish_steps=200)


def fast_certifier(**kw):
    """A ROACertifier with the fast sampler and a coarse bisection."""
    return ROACertifier(sampler=LangevinSampler(**FAST_SAMPLER),
                        search=BisectionSearch(rtol=0.05), **kw)


def whitened_region(case, kind="sublevel", rho=1.0):
    """The region of a ground-truth case at ``rho``, whitened by its preconditioner."""
    n = case.system.dim
    return Region(case.system, case.V, rho, kind=kind, transform=preconditioner(case.V, n),
                  dtype=torch.float64, device="cpu")


def region_pair(system, V, kind, rho=1.3, dtype=torch.float64, whiten=True):
    """The same region with its structured evaluation and with plain autograd."""
    T = preconditioner(V, system.dim) if whiten else None
    fast = Region(system, V, rho, kind=kind, transform=T, dtype=dtype)
    ref = Region(system, V, rho, kind=kind, transform=T, dtype=dtype, structure="none")
    return fast, ref


def legend_labels(ax):
    return [t.get_text() for t in ax.get_legend().get_texts()] if ax.get_legend() else []
