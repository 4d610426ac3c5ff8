"""Gaussian noise streams: independent of threads, one normal call per stream."""

import numpy as np
import torch


def test_gaussian_noise_streams_do_not_depend_on_threads():
    from roacert.sampling._noise import GaussianNoise

    draws = []
    for concurrent in (True, False):
        g = torch.Generator().manual_seed(5)
        noise = GaussianNoise(g, 256, 300)
        noise.concurrent = concurrent
        draws.append(torch.stack([noise.draw().clone() for _ in range(3)]))
    torch.testing.assert_close(draws[0], draws[1], rtol=0, atol=0)
    d = draws[0]
    # the two halves are different streams, and every draw is fresh
    assert not torch.equal(d[0, :128], d[0, 128:])
    assert not torch.equal(d[0], d[1])
    # standard normal: 230400 draws, so the mean is within 5 / sqrt(n) = 0.0104 and
    # the variance within 5 sqrt(2 / n) = 0.0147 of their values (5 sigma)
    n = d.numel()
    assert abs(float(d.mean())) < 5 / np.sqrt(n)
    assert abs(float(d.var()) - 1.0) < 5 * np.sqrt(2 / n)


def test_gaussian_noise_is_one_normal_call_per_stream_in_any_destination():
    from roacert.sampling._noise import GaussianNoise

    # block-wise filling (for the cache) consumes each stream as one normal_ call
    # on its half would, and a float64 destination receives the same numbers cast
    n, dim = 40, 3301
    g = torch.Generator().manual_seed(9)
    noise = GaussianNoise(g, n, dim)
    noise.block = 4096
    d1 = noise.draw().clone()
    d2 = noise.draw(out=torch.empty(n, dim, dtype=torch.float64))
    d3 = torch.empty(n, dim)
    assert noise.draw(out=d3) is d3
    g_ref = torch.Generator().manual_seed(9)
    seed = int(torch.randint(0, 2**62, (1,), generator=g_ref))
    second = torch.Generator().manual_seed(seed)
    for d in (d1, d2.float(), d3):
        first = torch.empty(n // 2, dim).normal_(generator=g_ref)
        rest = torch.empty(n - n // 2, dim).normal_(generator=second)
        torch.testing.assert_close(d, torch.cat([first, rest]), rtol=0, atol=0)
    assert d2.dtype == torch.float64
