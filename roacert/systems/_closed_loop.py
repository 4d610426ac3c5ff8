"""Plants under feedback: closed loops with input saturation, linearization and LQR."""

from __future__ import annotations

import numpy as np
import scipy.linalg
import torch

from roacert.exceptions import SystemShapeError
from roacert.systems._autograd import checked_output, jacobian_rows
from roacert.systems._base import _callable, _positive_int, _TensorCache
from roacert.systems._discrete import _TIMES

__all__ = ["ClosedLoop", "LinearFeedback", "linearize_plant", "lqr"]


class LinearFeedback:
    """Linear state feedback ``u = -K x``.

    Parameters
    ----------
    K : array-like of shape (n_inputs, dim)
        Gain, stored as a read-only float64 copy (e.g. from :func:`lqr`).

    Examples
    --------
    >>> import torch
    >>> from roacert.systems import LinearFeedback
    >>> LinearFeedback([[1.0, 2.0]])(torch.ones(1, 2, dtype=torch.float64))
    tensor([[-3.]], dtype=torch.float64)
    """

    def __init__(self, K):
        K = np.atleast_2d(np.asarray(K, dtype=np.float64))
        if K.ndim != 2:
            raise SystemShapeError(f"K must have shape (n_inputs, dim), got {K.shape}.")
        self._K = _TensorCache(K)

    K = property(lambda self: self._K.array, doc="Gain, read-only (n_inputs, dim) array.")

    def __call__(self, x):
        return -(x @ self._K.get(x).T)

    def __repr__(self):
        return f"LinearFeedback(K={np.array2string(self.K, precision=4, threshold=16)})"


class ClosedLoop:
    """The closed loop of a plant ``(x, u) -> x'`` and a controller ``x -> u``.

    ``f(x) = plant(x, sat(u_equilibrium + controller(x)))`` with ``sat`` the clamp
    to ``[u_min, u_max]``: a vector field ``dx/dt = f(x)`` (``time="continuous"``)
    or a map ``x_{k+1} = f(x_k)`` (``time="discrete"``).

    Parameters
    ----------
    plant : callable
        ``plant(x, u)`` maps states ``(batch, dim)`` and inputs
        ``(batch, n_inputs)`` to ``(batch, dim)``: the vector field or the
        successor state. Torch operations (or a :class:`torch.nn.Module`).
    controller : callable
        ``controller(x)`` maps ``(batch, dim)`` to ``(batch, n_inputs)`` (a
        :class:`torch.nn.Module`, a :class:`LinearFeedback`, any torch function).
    dim : int
        State dimension.
    u_min, u_max : float or array-like of shape (n_inputs,), default=None
        Saturation bounds of the applied input (None: no bound on that side).
    u_equilibrium : float or array-like of shape (n_inputs,), default=None
        Input that holds the plant at the origin (hover thrust, trim steering),
        added to the controller's output before saturation; None for 0.
    time : {"continuous", "discrete"}, default="continuous"

    Notes
    -----
    The origin is an equilibrium when ``plant(0, sat(u_equilibrium +
    controller(0))) = 0`` (a controller with ``controller(0) = 0`` and an
    ``u_equilibrium`` inside the bounds); check it with
    :func:`~roacert.systems.check_equilibrium`. The clamp's derivative is 1 inside
    the bounds and 0 outside, so the linearization at the origin is the unsaturated
    one when ``u_equilibrium`` lies strictly inside them.

    Examples
    --------
    >>> import torch
    >>> from roacert.systems import ClosedLoop, LinearFeedback
    >>> loop = ClosedLoop(lambda x, u: u, LinearFeedback([[2.0]]), dim=1, u_max=1.0)
    >>> loop(torch.tensor([[-1.0], [0.25]], dtype=torch.float64))
    tensor([[ 1.0000],
            [-0.5000]], dtype=torch.float64)
    """

    def __init__(self, plant, controller, *, dim, u_min=None, u_max=None,
                 u_equilibrium=None, time="continuous"):
        if time not in _TIMES:
            raise ValueError(f"time must be one of {_TIMES}, got {time!r}.")
        bounds = [None if b is None else np.atleast_1d(np.asarray(b, dtype=np.float64))
                  for b in (u_min, u_max)]
        if bounds[0] is not None and bounds[1] is not None and np.any(bounds[0] > bounds[1]):
            raise ValueError(f"u_min must not exceed u_max, got {u_min!r} > {u_max!r}.")
        self.plant = _callable(plant, "plant")
        self.controller = _callable(controller, "controller")
        self.dim = _positive_int(dim, "dim")
        self.time = time
        self._u_min, self._u_max = (None if b is None else _TensorCache(b) for b in bounds)
        self._u_eq = None if u_equilibrium is None else _TensorCache(
            np.atleast_1d(np.asarray(u_equilibrium, dtype=np.float64)))

    u_min = property(lambda self: None if self._u_min is None else self._u_min.array,
                     doc="Lower saturation bound (read-only array) or None.")
    u_max = property(lambda self: None if self._u_max is None else self._u_max.array,
                     doc="Upper saturation bound (read-only array) or None.")
    u_equilibrium = property(lambda self: None if self._u_eq is None else self._u_eq.array,
                             doc="Input added to the controller's output, or None.")

    def applied_input(self, x):
        """The saturated input ``sat(u_equilibrium + controller(x))``.

        Parameters
        ----------
        x : torch.Tensor of shape (batch, dim)

        Returns
        -------
        u : torch.Tensor of shape (batch, n_inputs)
        """
        u = self.controller(x)
        if self._u_eq is not None:
            u = u + self._u_eq.get(u)
        if self._u_min is None and self._u_max is None:
            return u
        lo = None if self._u_min is None else self._u_min.get(u)
        hi = None if self._u_max is None else self._u_max.get(u)
        return torch.clamp(u, min=lo, max=hi)

    def __call__(self, x):
        return self.plant(x, self.applied_input(x))

    def __repr__(self):
        name = getattr(self.plant, "__name__", type(self.plant).__name__)
        return f"ClosedLoop(plant={name}, dim={self.dim}, time={self.time!r})"


def linearize_plant(plant, dim, n_inputs, u_equilibrium=None, dtype=torch.float64,
                    device="cpu"):
    """``A = d plant / dx`` and ``B = d plant / du`` at the origin, by autograd.

    Parameters
    ----------
    plant : callable
        ``plant(x, u)``, ``(batch, dim), (batch, n_inputs) -> (batch, dim)``.
    dim : int
    n_inputs : int
    u_equilibrium : float or array-like of shape (n_inputs,), default=None
        The input at which to linearize (``plant(0, u_equilibrium) = 0``); None
        for 0.
    dtype : torch.dtype, default=torch.float64
    device : torch.device or str, default="cpu"

    Returns
    -------
    A : ndarray of shape (dim, dim)
    B : ndarray of shape (dim, n_inputs)

    Raises
    ------
    SystemShapeError
        If the plant does not return a torch tensor of ``dim`` values, or its
        output does not depend on ``(x, u)`` through autograd.
    """
    dim = _positive_int(dim, "dim")
    n_inputs = _positive_int(n_inputs, "n_inputs")
    u0 = np.zeros(n_inputs) if u_equilibrium is None else np.broadcast_to(
        np.asarray(u_equilibrium, dtype=np.float64), (n_inputs,))
    z0 = torch.cat([torch.zeros(dim, dtype=dtype), torch.tensor(np.array(u0), dtype=dtype)])
    z0 = z0.reshape(1, -1).to(device).requires_grad_(True)
    y = checked_output(lambda z: plant(z[:, :dim], z[:, dim:]), z0, dim, "the plant")
    AB = jacobian_rows(y, z0).detach().cpu().numpy().astype(np.float64)
    return AB[:, :dim], AB[:, dim:]


def lqr(A, B, Q, R, time="continuous"):
    """Gain ``K`` of the linear-quadratic regulator, ``u = -K x``.

    Minimises ``int (x^T Q x + u^T R u) dt`` for ``dx/dt = A x + B u``
    (``time="continuous"``: ``K = R^{-1} B^T S`` with ``S`` from
    :func:`scipy.linalg.solve_continuous_are`), or ``sum (x^T Q x + u^T R u)``
    for ``x_{k+1} = A x_k + B u_k`` (``"discrete"``: ``K = (R + B^T S B)^{-1}
    B^T S A`` with :func:`scipy.linalg.solve_discrete_are`).

    Parameters
    ----------
    A : array-like of shape (dim, dim)
    B : array-like of shape (dim, n_inputs)
    Q : array-like of shape (dim, dim)
        Symmetric positive semidefinite state weight.
    R : array-like of shape (n_inputs, n_inputs)
        Symmetric positive definite input weight.
    time : {"continuous", "discrete"}, default="continuous"

    Returns
    -------
    K : ndarray of shape (n_inputs, dim)
        With ``(A, B)`` stabilisable and ``(A, Q)`` detectable, ``A - B K`` is
        Hurwitz (discrete: Schur).

    Examples
    --------
    >>> import numpy as np
    >>> from roacert.systems import lqr
    >>> K = lqr([[0.0, 1.0], [0.0, 0.0]], [[0.0], [1.0]], np.eye(2), np.eye(1))
    >>> np.round(K, 4)
    array([[1.    , 1.7321]])
    """
    if time not in _TIMES:
        raise ValueError(f"time must be one of {_TIMES}, got {time!r}.")
    A, B, Q, R = (np.atleast_2d(np.asarray(M, dtype=np.float64)) for M in (A, B, Q, R))
    if time == "continuous":
        S = scipy.linalg.solve_continuous_are(A, B, Q, R)
        return np.linalg.solve(R, B.T @ S)
    S = scipy.linalg.solve_discrete_are(A, B, Q, R)
    return np.linalg.solve(R + B.T @ S @ B, B.T @ S @ A)
