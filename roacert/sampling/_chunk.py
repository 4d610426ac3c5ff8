"""The chains of one chunk and what they found: best states, largest value, counterexample."""

from __future__ import annotations

import torch

__all__ = ["Chunk"]


class Chunk:
    """Bookkeeping of one independent batched run of chains.

    Holds what every phase of ``LangevinSampler._sample_chunk`` reads and updates:
    the chunk's generator and noise, the region's scales, each chain's best value
    and state, the largest value seen anywhere and where, the first verified
    counterexample, and counts. ``noise`` (a
    :class:`~roacert.sampling._noise.GaussianNoise`) is set by the sampler after
    the starts are drawn: its seed is the generator's next draw.

    Parameters
    ----------
    region : Region
        The chunk's own copy of the region.
    generator : torch.Generator
        The chunk's generator (seeded by its child seed).
    scales : tuple (radius, q_scale)
        :func:`~roacert.sampling._starts.pilot_scales` of the region.
    y, q : torch.Tensor
        The start points and the monitored value there (the first record).
    stop_on_counterexample : bool
    """

    def __init__(self, region, generator, scales, y, q, stop_on_counterexample):
        self.region = region
        self.generator = generator
        self.noise = None
        self.n = y.shape[0]
        self.radius, self.q_scale = scales
        self.gscale = self.radius / self.q_scale
        self.dof = max(region.manifold_dim, 1)
        self.stop_on_counterexample = stop_on_counterexample
        self.best_q = q.clone()
        self.best_y = y.clone()
        # with the fused phase, the best raw points' retraction scales (see record)
        self.best_s = None
        self.max_value = float(q.max())
        self.argmax = y[int(torch.argmax(q))].clone()
        self.n_evaluations = self.n
        self.counterexample = None
        self.steps_run = 0

    @property
    def stopped(self):
        """Whether the run stops: a counterexample was found and stopping was asked."""
        return self.counterexample is not None and self.stop_on_counterexample

    def record(self, q_new, y_new, scale=None, index=None, active=None):
        """Take in one evaluation of the chains; return :attr:`stopped`.

        With ``scale`` (the fused phase), the states are ``scale * y_new``: the best
        raw points and their scales are kept, and multiplied once after it; with
        ``index``, the values are those of the chains ``index`` only; with
        ``active``, only those chains' best states may change. Values ``>= 0`` are
        re-checked as counterexamples in float64 (the first 8).
        """
        best_q, best_y = self.best_q, self.best_y
        if index is None:
            improved = q_new > best_q
            if active is not None:
                improved &= active
            torch.where(improved, q_new, best_q, out=best_q)
            torch.where(improved[:, None], y_new, best_y, out=best_y)
        else:
            improved = q_new > best_q[index]
            best_q[index] = torch.where(improved, q_new, best_q[index])
            best_y[index] = torch.where(improved[:, None], y_new, best_y[index])
        if scale is not None:
            if self.best_s is None:
                self.best_s = torch.ones_like(best_q)
            torch.where(improved, scale, self.best_s, out=self.best_s)

        def state_of(i):
            return y_new[i] if scale is None else y_new[i] * scale[i]

        m = int(torch.argmax(q_new))
        qm = float(q_new[m])
        if qm > self.max_value:
            self.max_value = qm
            self.argmax = state_of(m).clone()
        self.n_evaluations += q_new.shape[0]
        if qm >= 0 and self.counterexample is None:
            for idx in torch.nonzero(q_new >= 0)[:8, 0]:
                x_cex = self.region.verify_counterexample(state_of(idx))
                if x_cex is not None:
                    self.counterexample = x_cex
                    break
        return self.stopped
