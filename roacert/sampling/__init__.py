"""Samplers that explore a region and report each chain's largest monitored value."""

from roacert.sampling._langevin import LangevinSampler, SampleResult

__all__ = ["LangevinSampler", "SampleResult"]
