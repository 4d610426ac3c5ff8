"""Discrete-time systems ``x_{k+1} = F(x_k)`` and one-step discretizations of ODEs."""

from __future__ import annotations

import math

import numpy as np

from roacert.systems._base import _callable, _overrides_call, _positive_int

__all__ = ["DiscreteSystem", "discretize", "is_discrete"]

_TIMES = ("continuous", "discrete")


def is_discrete(system):
    """Whether ``system`` is a map ``x_{k+1} = F(x_k)`` rather than a vector field.

    Parameters
    ----------
    system : callable
        Its attribute ``time`` says which: ``"discrete"`` or ``"continuous"``
        (:class:`DiscreteSystem` and :class:`ODESystem` set it); a callable
        without one is a vector field ``dx/dt = f(x)``.

    Returns
    -------
    bool

    Raises
    ------
    ValueError
        If ``system.time`` is neither ``"continuous"`` nor ``"discrete"``.
    """
    time = getattr(system, "time", "continuous")
    if time not in _TIMES:
        raise ValueError(f"{system!r} has time = {time!r}; it must be 'continuous' or "
                         "'discrete'.")
    return time == "discrete"


class DiscreteSystem:
    """Discrete-time system ``x_{k+1} = F(x_k)`` given by a torch function.

    Parameters
    ----------
    F : callable
        Maps a ``(batch, dim)`` tensor of states to the ``(batch, dim)`` tensor of
        their successors, of the same dtype and device, built from differentiable
        torch operations. The origin must be a fixed point, ``F(0) = 0``.
    dim : int
        State dimension.
    name : str, default=None
        Label used in ``repr``; defaults to the name of ``F``.

    Attributes
    ----------
    time : str
        ``"discrete"`` (see :func:`is_discrete`).

    See Also
    --------
    discretize : One explicit Euler or Runge-Kutta step of an ODE.
    check_schur : Local exponential stability of the linearization.

    Notes
    -----
    :class:`~roacert.ROACertifier` certifies a map by the decrease ratio
    ``(V(F(x)) - V(x)) / V(x)`` on the sublevel set; :doc:`/certificate` says
    what that proves.

    Examples
    --------
    >>> import torch
    >>> from roacert.systems import DiscreteSystem, is_discrete
    >>> F = DiscreteSystem(lambda x: 0.5 * x, dim=2, name="half")
    >>> F(torch.ones(1, 2))
    tensor([[0.5000, 0.5000]])
    >>> is_discrete(F)
    True
    """

    time = "discrete"

    def __init__(self, F, dim, name=None):
        self.F = _callable(F, "F")
        self.dim = _positive_int(dim, "dim")
        self.name = name

    def __call__(self, x):
        return self.F(x)

    def linear_part(self):
        """Structure hook: the matrix ``A`` when ``F(x) = A x`` exactly, else None.

        ``F`` is linear when it exposes ``linear_part()`` itself (a
        :class:`~roacert.systems.LinearSystem` used as a map, or a step of
        :func:`discretize` of one). A subclass that overrides ``__call__`` returns
        None.

        Returns
        -------
        A : ndarray of shape (dim, dim) or None
        """
        if _overrides_call(self, DiscreteSystem):
            return None
        hook = getattr(self.F, "linear_part", None)
        A = hook() if callable(hook) else None
        return None if A is None else np.asarray(A, dtype=np.float64)

    def __repr__(self):
        name = self.name if self.name is not None else getattr(self.F, "__name__", "F")
        return f"DiscreteSystem(F={name}, dim={self.dim})"


_METHODS = ("euler", "rk4")


def explicit_step(f, x, dt, method):
    """``x`` advanced by one explicit ``"euler"`` or ``"rk4"`` step of ``dx/dt = f(x)``."""
    if method == "euler":
        return x + dt * f(x)
    k1 = f(x)
    k2 = f(x + (0.5 * dt) * k1)
    k3 = f(x + (0.5 * dt) * k2)
    k4 = f(x + dt * k3)
    return x + (dt / 6.0) * (k1 + 2.0 * k2 + 2.0 * k3 + k4)


def check_step(dt, method):
    """``dt`` as a positive float, with ``method`` one of the explicit methods."""
    dt = float(dt)
    if not (math.isfinite(dt) and dt > 0):
        raise ValueError(f"dt must be positive and finite, got {dt!r}.")
    if method not in _METHODS:
        raise ValueError(f"method must be one of {_METHODS}, got {method!r}.")
    return dt


class _ExplicitStep:
    """One explicit step ``x + dt * (weighted stages of f)`` of an autonomous ODE."""

    def __init__(self, f, dt, method):
        self.f = f
        self.dt = dt
        self.method = method

    @property
    def __name__(self):
        name = getattr(self.f, "name", None) or getattr(self.f, "__name__", None)
        return f"{self.method}({name or type(self.f).__name__}, dt={self.dt:g})"

    def __call__(self, x):
        return explicit_step(self.f, x, self.dt, self.method)

    def linear_part(self):
        """The step's matrix when ``f(x) = M x``: the method's polynomial in ``dt M``."""
        hook = getattr(self.f, "linear_part", None)
        M = hook() if callable(hook) else None
        if M is None:
            return None
        hM = self.dt * np.asarray(M, dtype=np.float64)
        n_terms = 1 if self.method == "euler" else 4
        step, power = np.eye(hM.shape[0]), np.eye(hM.shape[0])
        for k in range(1, n_terms + 1):
            power = power @ hM / k
            step = step + power
        return step


def discretize(system, dt, method="euler"):
    """One explicit step of ``dx/dt = f(x)`` as a discrete-time system.

    Parameters
    ----------
    system : callable with attribute ``dim``
        The vector field ``f``.
    dt : float
        Step length, positive.
    method : {"euler", "rk4"}, default="euler"
        ``"euler"``: ``x + dt f(x)``; ``"rk4"``: the classical fourth-order
        Runge-Kutta step.

    Returns
    -------
    step : DiscreteSystem
        ``x_{k+1} = step(x_k)``; the origin stays a fixed point when ``f(0) = 0``.
        For a :class:`~roacert.systems.LinearSystem` its ``linear_part()`` is the
        exact step matrix (``I + dt M``, or the Taylor polynomial of degree 4 of
        ``exp(dt M)``).
    """
    if is_discrete(system):
        raise ValueError(f"{system!r} is already discrete-time.")
    dim = getattr(system, "dim", None)
    if dim is None:
        raise ValueError(f"{system!r} has no attribute `dim`.")
    dt = check_step(dt, method)
    step = _ExplicitStep(system, dt, method)
    return DiscreteSystem(step, dim=dim, name=step.__name__)
