"""Typed errors raised by roacert.

Each error subclasses the built-in exception that scikit-learn users expect
(:class:`ValueError` for bad input, :class:`RuntimeError` for numerical faults),
so ``except ValueError`` keeps working, while callers that care can catch the
precise type.
"""

__all__ = [
    "RoacertError",
    "SystemShapeError",
    "NonFiniteValueError",
    "NotPositiveDefiniteError",
    "NotAnEquilibriumError",
    "NotLocallyStableError",
    "UnboundedLevelSetError",
]


class RoacertError(Exception):
    """Base class of every error raised on purpose by roacert."""


class SystemShapeError(RoacertError, ValueError):
    """The system or candidate returned an array of the wrong shape, dtype or device."""


class NonFiniteValueError(RoacertError, RuntimeError):
    """The system or candidate produced NaN or inf at a state inside the region."""


class NotPositiveDefiniteError(RoacertError, ValueError):
    """The candidate ``V`` is not positive definite (``V(0) != 0`` or ``V <= 0`` at ``x != 0``)."""


class NotAnEquilibriumError(RoacertError, ValueError):
    """The origin is not an equilibrium of the system (``f(0) != 0``)."""


class NotLocallyStableError(RoacertError, ValueError):
    """The linearization at the origin is not Hurwitz: no region of attraction to certify."""


class UnboundedLevelSetError(RoacertError, ValueError):
    """``{V <= rho}`` is unbounded in some direction (``V`` is not radially unbounded)."""
