"""The torch intra-op thread count of a fit: one thread for a small problem.

A small problem (``dim`` times the chains of one chunk below :data:`SMALL_WORK`)
gains nothing from a thread pool, whose operations are too small to split, and
loses up to tenfold while another process keeps the cores busy, because OpenMP
threads spin-wait for a core at every parallel region. :func:`fit_threads` runs
such a fit (``ROACertifier.fit`` and ``certify_level``, ``LangevinSampler.sample``)
on one thread and restores the previous count afterwards.

A count the user chose is kept: when ``OMP_NUM_THREADS`` or ``MKL_NUM_THREADS`` is
set, or ``torch.get_num_threads()`` differs from its value when roacert was first
imported, nothing is changed. ``torch.set_num_interop_threads`` is never called (it
raises once torch has started work).
"""

from __future__ import annotations

import contextlib
import os
from numbers import Integral

import torch

__all__ = ["SMALL_WORK", "fit_threads", "threads_for"]

# dim x chains per chunk below which a fit runs on one thread. Measured on two shared
# cores (``python -m benchmarks throughput --parts threads``, the fastest of three
# ``certify_level`` runs; benchmarks/results/throughput_threads.log): from 2e3 to 1e5
# two threads took 1.00-1.12 times as long as one on the general (Van der Pol, cubic)
# and the linear-quadratic paths, and up to 27 times in a run that met other load
SMALL_WORK = 200_000

_ENV_VARIABLES = ("OMP_NUM_THREADS", "MKL_NUM_THREADS")
_IMPORT_THREADS = torch.get_num_threads()


def user_set_threads():
    """Whether the user chose the thread count (environment, or a changed count).

    Returns
    -------
    chosen : bool
    """
    return (any(os.environ.get(name) for name in _ENV_VARIABLES)
            or torch.get_num_threads() != _IMPORT_THREADS)


def work_size(dim, sampler):
    """``dim`` times the chains of the sampler's largest chunk, or None when unknown.

    Parameters
    ----------
    dim : object
        The system's ``dim`` (anything but a positive int gives None).
    sampler : sampler step
        Its ``chunk_sizes(dim)`` when it has one, else its ``n_chains``.

    Returns
    -------
    size : int or None
    """
    if not isinstance(dim, Integral) or isinstance(dim, bool) or dim < 1:
        return None
    try:
        chains = (max(sampler.chunk_sizes(int(dim))) if hasattr(sampler, "chunk_sizes")
                  else sampler.get_params()["n_chains"])
    except Exception:  # an invalid parameter: the fit's own validation reports it
        return None
    if not isinstance(chains, Integral) or isinstance(chains, bool) or chains < 1:
        return None
    return int(dim) * int(chains)


def threads_for(size):
    """The thread count of a fit of work ``size`` (``dim`` x chains per chunk).

    Parameters
    ----------
    size : int or None

    Returns
    -------
    n_threads : int
        1 for a small problem unless the user chose the count, else the current one.
    """
    current = torch.get_num_threads()
    if size is None or size >= SMALL_WORK or user_set_threads():
        return current
    return 1


@contextlib.contextmanager
def fit_threads(dim, sampler):
    """Run the block on :func:`threads_for` threads and restore the count afterwards.

    The count is restored also when the block raises. The thread count is a setting
    of the whole process: fits run at the same time in threads of one process share
    it.

    Parameters
    ----------
    dim : object
        The system's ``dim``.
    sampler : sampler step

    Yields
    ------
    n_threads : int
        The thread count inside the block.
    """
    before = torch.get_num_threads()
    n = threads_for(work_size(dim, sampler))
    if n != before:
        torch.set_num_threads(n)
    try:
        yield n
    finally:
        if torch.get_num_threads() != before:
            torch.set_num_threads(before)
