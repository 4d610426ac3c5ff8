"""Plain-function systems and the shared tensor cache of parameterised systems."""

from __future__ import annotations

import numpy as np
import torch

__all__ = ["ODESystem"]


def _overrides_call(obj, cls):
    """Whether ``obj``'s class overrides ``cls.__call__``.

    Its stored parameters then need not describe what it computes, so no closed
    form of ``cls`` (a matrix, a quadratic form, a polynomial) may stand for it.
    """
    return type(obj).__call__ is not cls.__call__


def _positive_int(value, name):
    """``value`` as an int, or ValueError unless it is a positive integer (not a bool)."""
    if isinstance(value, bool) or int(value) != value or value < 1:
        raise ValueError(f"{name} must be a positive integer, got {value!r}.")
    return int(value)


def _callable(fn, name):
    if not callable(fn):
        raise TypeError(f"{name} must be callable, got {type(fn).__name__}.")
    return fn


class _TensorCache:
    """Torch copies of a numpy array, one per ``(dtype, device)``.

    The array is copied and made read-only on construction, so a cached
    tensor can never go stale. With ``dtype`` (an index array, say) every copy has
    that dtype and only the device follows ``like``. Fingerprints hash the array
    only, never the copies (:func:`roacert.fingerprint`).
    """

    def __init__(self, array, dtype=None):
        array = np.array(array, dtype=np.float64 if dtype is None else None, copy=True)
        array.setflags(write=False)
        self.array = array
        self.dtype = dtype
        self._tensors = {}

    def get(self, like):
        """Return the array as a tensor with the dtype and device of ``like``.

        ``like`` is a tensor, or a device when the cache has a fixed ``dtype``.
        """
        device = like if isinstance(like, (str, torch.device)) else like.device
        dtype = self.dtype if self.dtype is not None else like.dtype
        key = (dtype, device)
        tensor = self._tensors.get(key)
        if tensor is None:
            tensor = torch.tensor(np.array(self.array), dtype=dtype, device=device)
            self._tensors[key] = tensor
        return tensor

    def __setstate__(self, state):
        self.__dict__.update({"dtype": None, **state})  # pickles from before dtype
        # pickle rebuilds the array writable: read-only again, so that a cached
        # tensor can never go stale
        self.array.setflags(write=False)

    def __getstate__(self):
        # Tensors on a GPU do not travel well through pickle; rebuild them lazily.
        return {"array": self.array, "dtype": self.dtype, "_tensors": {}}


class ODESystem:
    """Autonomous ODE ``dx/dt = f(x)`` given by a plain torch function.

    Parameters
    ----------
    f : callable
        Maps a ``(batch, dim)`` tensor to a ``(batch, dim)`` tensor of the same
        dtype and device. It must be built from differentiable torch
        operations: the sampler takes second derivatives through it.
    dim : int
        State dimension.
    name : str, default=None
        Label used in ``repr``; defaults to the name of ``f``.

    Attributes
    ----------
    time : str
        ``"continuous"`` (see :func:`~roacert.systems.is_discrete`).

    See Also
    --------
    VanDerPol, LinearSystem : Systems with stored parameters.
    DiscreteSystem : Maps ``x_{k+1} = F(x_k)``.

    Examples
    --------
    >>> import torch
    >>> from roacert.systems import ODESystem
    >>> sys = ODESystem(lambda x: -x + x**3, dim=2, name="cubic")
    >>> sys(torch.ones(3, 2)).shape
    torch.Size([3, 2])
    """

    time = "continuous"

    def __init__(self, f, dim, name=None):
        self.f = _callable(f, "f")
        self.dim = _positive_int(dim, "dim")
        self.name = name

    def __call__(self, x):
        return self.f(x)

    def discretize(self, dt, method="euler"):
        """One explicit step of length ``dt`` as a discrete-time system.

        See :func:`~roacert.systems.discretize`.

        Parameters
        ----------
        dt : float
        method : {"euler", "rk4"}, default="euler"

        Returns
        -------
        step : DiscreteSystem
        """
        from roacert.systems._discrete import discretize

        return discretize(self, dt, method)

    def __repr__(self):
        name = self.name if self.name is not None else getattr(self.f, "__name__", "f")
        return f"ODESystem(f={name}, dim={self.dim})"
