"""Gaussian noise of the Langevin chains, drawn from two streams at once on CPU."""

from __future__ import annotations

import os
import threading
from concurrent.futures import ThreadPoolExecutor

import torch

__all__ = ["GaussianNoise"]

# Below this many draws the thread hand-off costs more than it saves.
_CONCURRENT_MIN = 1 << 15

# On CPU each stream fills its rows in blocks of this many numbers (a multiple of
# 16): torch's float32 normal_ writes uniforms, then transforms them in place, and
# a block that stays in cache between the two passes costs half as much as a
# large tensor. The numbers are those of one normal_ call on the whole half.
_BLOCK = 1 << 16


def _fill(t, generator, block):
    """``t.normal_(generator=generator)`` in blocks of ``block`` numbers (0: one call)."""
    flat = t.view(-1)
    m = flat.numel()
    if not block or m <= block + 16:
        flat.normal_(generator=generator)
        return
    # every block but the last is a multiple of 16 long and the last one is at
    # least 16 long, so the stream is consumed as by one call on the whole
    stops = list(range(block, m - 16, block)) + [m]
    start = 0
    for stop in stops:
        flat[start:stop].normal_(generator=generator)
        start = stop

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
        self.block = _BLOCK if device.type == "cpu" and dtype == torch.float32 else 0

    def draw(self, out=None):
        """Fill and return the ``(n, dim)`` draw.

        Parameters
        ----------
        out : torch.Tensor of shape (n, dim), optional
            Where to put the draw. A contiguous tensor of the noise's dtype is
            filled directly; any other is filled from the internal buffer (cast).
            Without it, the internal buffer is returned (overwritten by the next
            draw). The numbers are the same either way.
        """
        direct = out is not None and out.dtype == self.buffer.dtype \
            and out.is_contiguous() and out.device == self.buffer.device
        target = out if direct else self.buffer
        first, rest = target[: self.split], target[self.split:]
        if self.concurrent:
            job = _pool().submit(_fill, rest, self.second, self.block)
            _fill(first, self.generator, self.block)
            job.result()
        else:
            _fill(first, self.generator, self.block)
            _fill(rest, self.second, self.block)
        if out is None or direct:
            return target
        return out.copy_(target)
