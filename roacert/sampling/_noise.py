"""Gaussian noise of the Langevin chains, drawn from two streams at once on CPU."""

from __future__ import annotations

import os
import threading
from concurrent.futures import ThreadPoolExecutor

import torch

__all__ = ["GaussianNoise"]

# Below this many draws the thread hand-off costs more than it saves.
_CONCURRENT_MIN = 1 << 15

_POOL = None
_POOL_PID = None
_POOL_LOCK = threading.Lock()


def _pool():
    """One worker thread per process (recreated in a forked child)."""
    global _POOL, _POOL_PID
    with _POOL_LOCK:
        if _POOL is None or _POOL_PID != os.getpid():
            _POOL = ThreadPoolExecutor(max_workers=1, thread_name_prefix="roacert-noise")
            _POOL_PID = os.getpid()
        return _POOL


class GaussianNoise:
    """Standard normal ``(n, dim)`` draws for the chains of one chunk.

    The first ``n // 2`` rows come from the chunk's generator, the others from a
    second generator seeded by one draw of the first. On CPU the two halves are
    filled concurrently: torch's CPU generator is serial, and the draw was the
    largest cost of a step after the matrix product. Which rows come from which
    stream depends on ``n`` only, so the draws are the same however many threads
    run them, and each chain's noise is one stream's, independent of the others'.

    Parameters
    ----------
    generator : torch.Generator
        The chunk's generator (on the chains' device).
    n, dim : int
    dtype : torch.dtype, default=torch.float32
    device : torch.device or str, default="cpu"
    """

    def __init__(self, generator, n, dim, dtype=torch.float32, device="cpu"):
        device = torch.device(device)
        self.generator = generator
        seed = int(torch.randint(0, 2**62, (1,), generator=generator, device=device))
        self.second = torch.Generator(device=device)
        self.second.manual_seed(seed)
        self.buffer = torch.empty(n, dim, dtype=dtype, device=device)
        self.split = n // 2
        self.concurrent = device.type == "cpu" and n * dim >= _CONCURRENT_MIN

    def draw(self):
        """Fill and return the ``(n, dim)`` buffer (overwritten by the next draw)."""
        first, rest = self.buffer[: self.split], self.buffer[self.split:]
        if self.concurrent:
            job = _pool().submit(rest.normal_, generator=self.second)
            first.normal_(generator=self.generator)
            job.result()
        else:
            first.normal_(generator=self.generator)
            rest.normal_(generator=self.second)
        return self.buffer
