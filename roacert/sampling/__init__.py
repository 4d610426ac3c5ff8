"""Samplers that explore a region and report each chain's largest monitored value.

:class:`Region` is the searched set at one level (what a sampler's ``sample``
takes), and :func:`preconditioner` its whitening; :class:`~roacert.ROACertifier`
builds both itself, so they are needed only to run a sampler on its own.
"""

from roacert._region import Region, preconditioner
from roacert.sampling._langevin import LangevinSampler, SampleResult

__all__ = ["LangevinSampler", "SampleResult", "Region", "preconditioner"]
