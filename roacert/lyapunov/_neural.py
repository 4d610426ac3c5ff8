"""Neural-network candidates, positive definite by construction."""

from __future__ import annotations

from numbers import Integral, Real

import numpy as np
import torch
from sklearn.base import BaseEstimator
from sklearn.utils import check_random_state
from sklearn.utils._param_validation import Interval, StrOptions

from roacert.systems._autograd import jacobian_rows

__all__ = ["NeuralLyapunov"]

_ACTIVATIONS = {
    "tanh": torch.nn.Tanh,
    "softplus": torch.nn.Softplus,
    "leaky_relu": torch.nn.LeakyReLU,
    "relu": torch.nn.ReLU,
}


class NeuralLyapunov(BaseEstimator, torch.nn.Module):
    """Neural Lyapunov candidate, positive definite for every value of its weights.

    ``norm="l2"``: ``V(x) = |phi(x) - phi(0)|^2 + x^T (eps I + R^T R) x``;
    ``norm="l1"``: ``V(x) = |phi(x) - phi(0)|_1 + |(eps I + R^T R) x|_1``
    (the form of Yang et al., 2024), with ``phi`` a multilayer perceptron and
    ``R`` a trainable ``(r_rows, dim)`` matrix. ``V(0) = 0`` exactly, and
    ``V(x) >= eps |x|^2`` (``l2``) or ``>= eps |x|_2`` (``l1``) away from it.

    Parameters
    ----------
    dim : int
        State dimension.
    hidden_sizes : tuple of int, default=(32, 32)
        Widths of the hidden layers of ``phi``.
    n_outputs : int, default=1
        Outputs of ``phi``.
    activation : {"tanh", "softplus", "leaky_relu", "relu"}, default="tanh"
        Activation of the hidden layers. ``"tanh"`` and ``"softplus"`` make ``V``
        twice differentiable (the sampler takes second derivatives).
    eps : float, default=0.01
        Weight of ``|x|^2`` in the quadratic term, positive.
    r_rows : int, default=None
        Rows of ``R``; None for ``dim``.
    norm : {"l2", "l1"}, default="l2"
        The form of ``V`` above.
    random_state : int, RandomState instance or None, default=None
        Seeds the initial weights (through a local ``torch.Generator``): the
        layers of ``phi`` uniform in ``+-1/sqrt(fan_in)`` as in
        :class:`torch.nn.Linear`, ``R`` standard normal over ``sqrt(dim)``.
    dtype : torch.dtype, default=torch.float64
        Precision of the weights; evaluate ``V`` on states of this dtype.

    Attributes
    ----------
    phi : torch.nn.Sequential
    R : torch.nn.Parameter of shape (r_rows, dim)

    See Also
    --------
    QuadraticLyapunov : The quadratic candidate of the linearization.

    Notes
    -----
    Unlike the estimators, the network is built (and its parameters checked)
    when the object is made: a :class:`torch.nn.Module` owns its parameters, so
    that it can be moved with ``.to()``, saved by ``state_dict`` and optimised.
    :func:`sklearn.base.clone` and ``set_params`` rebuild it from the parameters
    (the same weights for an integer ``random_state``; trained weights are not
    copied: use :func:`copy.deepcopy` or ``state_dict`` for those). Training
    (a ``fit``) is not provided yet: train the weights with any torch optimiser,
    then certify the result.

    References
    ----------
    L. Yang, H. Dai, Z. Shi, C.-J. Hsieh, R. Tedrake and H. Zhang, "Lyapunov-stable
    neural control for state and output feedback: a novel formulation", ICML 2024.

    Examples
    --------
    >>> import torch
    >>> from roacert.lyapunov import NeuralLyapunov
    >>> V = NeuralLyapunov(dim=2, hidden_sizes=(8,), random_state=0)
    >>> V(torch.zeros(1, 2, dtype=torch.float64))
    tensor([0.], dtype=torch.float64, grad_fn=<AddBackward0>)
    """

    _parameter_constraints = {
        "dim": [Interval(Integral, 1, None, closed="left")],
        "hidden_sizes": ["array-like"],
        "n_outputs": [Interval(Integral, 1, None, closed="left")],
        "activation": [StrOptions(set(_ACTIVATIONS))],
        "eps": [Interval(Real, 0, None, closed="neither")],
        "r_rows": [Interval(Integral, 1, None, closed="left"), None],
        "norm": [StrOptions({"l2", "l1"})],
        "random_state": ["random_state"],
        "dtype": [torch.dtype],
    }

    def __init__(self, *, dim, hidden_sizes=(32, 32), n_outputs=1, activation="tanh",
                 eps=0.01, r_rows=None, norm="l2", random_state=None,
                 dtype=torch.float64):
        torch.nn.Module.__init__(self)
        self.dim = dim
        self.hidden_sizes = hidden_sizes
        self.n_outputs = n_outputs
        self.activation = activation
        self.eps = eps
        self.r_rows = r_rows
        self.norm = norm
        self.random_state = random_state
        self.dtype = dtype
        self._build()

    def _build(self):
        self._validate_params()
        sizes = [int(s) for s in np.atleast_1d(self.hidden_sizes)]
        if any(s < 1 for s in sizes):
            raise ValueError(f"hidden_sizes must be positive, got {self.hidden_sizes!r}.")
        rng = check_random_state(self.random_state)
        gen = torch.Generator().manual_seed(int(rng.randint(np.iinfo(np.int32).max)))
        widths = [int(self.dim), *sizes, int(self.n_outputs)]
        layers = []
        for k, (n_in, n_out) in enumerate(zip(widths[:-1], widths[1:], strict=True)):
            layer = torch.nn.Linear(n_in, n_out, dtype=self.dtype)
            bound = 1.0 / np.sqrt(n_in)
            with torch.no_grad():
                for p in (layer.weight, layer.bias):
                    p.copy_((2.0 * torch.rand(p.shape, generator=gen, dtype=self.dtype)
                             - 1.0) * bound)
            layers.append(layer)
            if k < len(widths) - 2:
                layers.append(_ACTIVATIONS[self.activation]())
        self.phi = torch.nn.Sequential(*layers)
        rows = int(self.dim) if self.r_rows is None else int(self.r_rows)
        R = torch.randn(rows, int(self.dim), generator=gen, dtype=self.dtype)
        self.R = torch.nn.Parameter(R / np.sqrt(int(self.dim)))

    def set_params(self, **params):
        """Set parameters and rebuild the network from them (fresh weights).

        Returns
        -------
        self : NeuralLyapunov
        """
        super().set_params(**params)
        self._build()
        return self

    def gram_matrix(self):
        """``eps I + R^T R``, the matrix of the quadratic term (a tensor)."""
        eye = torch.eye(self.R.shape[1], dtype=self.R.dtype, device=self.R.device)
        return self.eps * eye + self.R.T @ self.R

    def forward(self, x):
        """Evaluate ``V``.

        Parameters
        ----------
        x : torch.Tensor of shape (batch, dim)

        Returns
        -------
        v : torch.Tensor of shape (batch,)
        """
        z = self.phi(x) - self.phi(torch.zeros_like(x[:1]))
        Mx = x @ self.gram_matrix()  # rows (M x)^T, M symmetric
        if self.norm == "l1":
            return z.abs().sum(dim=-1) + Mx.abs().sum(dim=-1)
        return (z * z).sum(dim=-1) + (Mx * x).sum(dim=-1)

    @property
    def hessian_at_origin(self):
        """Hessian at the origin, ``2 (J^T J + eps I + R^T R)`` (``norm="l2"`` only).

        ``J`` is the Jacobian of ``phi`` at 0, taken by autograd. With
        ``norm="l1"``, ``V`` is not differentiable at the origin and has no such
        method (``hasattr`` is False).

        Returns
        -------
        hessian_at_origin : callable
            Returns an ndarray of shape (dim, dim), float64.
        """
        if self.norm != "l2":
            raise AttributeError("an l1 NeuralLyapunov is not differentiable at the "
                                 "origin: it has no Hessian there")
        return self._hessian_l2

    def _hessian_l2(self):
        R = self.R
        x0 = torch.zeros(1, R.shape[1], dtype=R.dtype, device=R.device, requires_grad=True)
        J = jacobian_rows(self.phi(x0).reshape(1, -1), x0)
        with torch.no_grad():
            H = 2.0 * (J.T @ J + self.gram_matrix())
        return H.detach().cpu().numpy().astype(np.float64)
