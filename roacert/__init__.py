"""roacert: statistical certification of regions of attraction via extreme value theory.

The main entry point is :class:`ROACertifier`::

    from roacert import ROACertifier
    from roacert.systems import VanDerPol
    from roacert.lyapunov import QuadraticLyapunov

    system = VanDerPol()
    V = QuadraticLyapunov.from_linearization(system)
    cert = ROACertifier(confidence=0.99, random_state=0).fit(system, V)
    cert.certified_rho_
"""

from roacert._certifier import LevelResult, ROACertifier
from roacert._record import check_certificate, fingerprint, load_certificate
from roacert._version import __version__
from roacert.sampling import LangevinSampler
from roacert.search import BisectionSearch
from roacert.tail import BlockMaxima, GEVTailEstimator

__all__ = [
    "ROACertifier",
    "LevelResult",
    "LangevinSampler",
    "BlockMaxima",
    "GEVTailEstimator",
    "BisectionSearch",
    "load_certificate",
    "check_certificate",
    "fingerprint",
    "__version__",
]
