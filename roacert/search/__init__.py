"""Searches over the level ``rho``."""

from roacert.search._bisection import BisectionSearch

__all__ = ["BisectionSearch"]
