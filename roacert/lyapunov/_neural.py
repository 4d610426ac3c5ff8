"""Neural-network candidates, positive definite by construction."""

from __future__ import annotations

import copy
from numbers import Integral, Real

import numpy as np
import torch
from sklearn.base import BaseEstimator
from sklearn.utils import check_random_state
from sklearn.utils._param_validation import HasMethods, Interval, StrOptions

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
    ``V(x) >= eps |x|^2`` (``l2``) or ``>= eps |x|_2`` (``l1``) away from it. The
    ``l1`` form is locally the norm ``|C x|_1`` (:attr:`local_norm_matrix`), whose
    logarithmic norm covers the core of a certificate (:doc:`/certificate`).

    Parameters
    ----------
    dim : int
        State dimension.
    hidden_sizes : tuple of int, default=(64, 64)
        Widths of the hidden layers of ``phi``.
    n_outputs : int, default=8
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
    training_dtype : torch.dtype or None, default=torch.float32
        Precision of the Adam steps of :meth:`fit` (on a copy of the network; the
        labels, the certifications and the kept weights are in ``dtype``); None
        for ``dtype``.
    n_rounds : int, default=3
        Training rounds of :meth:`fit`, each followed by a certification.
    n_iter : int, default=1500
        Adam iterations per round.
    lr : float, default=1e-2
        Adam learning rate.
    level_quantile : float, default=0.98
        ``V`` is trained towards ``J / j0``, with ``J`` the simulated cost to go
        and ``j0`` this quantile of ``J`` over the converging training states: the
        level 1 of the target encloses this share of them.
    margin : float, default=0.5
        The decrease term asks ``Vdot <= -margin |x|^2 / j0`` (the target has
        ``Vdot = -|x|^2 / j0``) below 1.3 times the target level.
    loss_weights : tuple of 4 floats, default=(1.0, 10.0, 0.1, 3.0)
        Weights of the fit, outside, Zubov and decrease terms.
    n_samples : int, default=4000
        Simulated (labelled) training states, uniform in the domain.
    n_backward : int, default=100
        Trajectories integrated backward in time from converging training
        states, whose states (with their cost to go) are labelled data near the
        boundary of the region of attraction; 0 for none.
    n_collocation : int, default=1000
        Fresh unlabelled states per iteration (Zubov and decrease terms), half of
        them drawn near the target level.
    batch_size : int, default=2000
        Labelled states per iteration (drawn with replacement).
    t_end, dt : float, default=30.0, 0.02
        Horizon and RK4 step of the simulations.
    certifier : ROACertifier or None, default=None
        Certifier of each round (cloned, seeded from ``random_state``); None uses
        ``ROACertifier(sampler=LangevinSampler(n_chains=128, n_steps=150,
        n_polish_steps=300),
        search=BisectionSearch(rtol=0.01), confirm=False, confidence=0.99)``.
    device : str or torch.device, default="cpu"
        Where :meth:`fit` trains (the network is moved there).
    verbose : int, default=0
        One progress line per round when positive.

    Attributes
    ----------
    phi : torch.nn.Sequential
    R : torch.nn.Parameter of shape (r_rows, dim)
    history_ : pandas.DataFrame
        After :meth:`fit`: one row per round (``round``, ``loss`` and its terms,
        ``rho_target``, ``certified_rho``, ``certified_share``, ``time_s``...).
    domain_ : ndarray of shape (2, dim)
        Lower and upper corners of the training box.
    j0_ : float
        The ``j0`` used (the simulated cost to go of the target's level 1).
    best_round_ : int
        The round whose weights were kept (largest certified share).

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
    (:meth:`fit`) is a heuristic that makes a *candidate*; only a certifier run
    on the trained ``V`` proves anything about it.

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
        "training_dtype": [torch.dtype, None],
        "n_rounds": [Interval(Integral, 1, None, closed="left")],
        "n_iter": [Interval(Integral, 0, None, closed="left")],
        "lr": [Interval(Real, 0, None, closed="neither")],
        "level_quantile": [Interval(Real, 0, 1, closed="right")],
        "margin": [Interval(Real, 0, None, closed="left")],
        "loss_weights": ["array-like"],
        "n_samples": [Interval(Integral, 1, None, closed="left")],
        "n_backward": [Interval(Integral, 0, None, closed="left")],
        "n_collocation": [Interval(Integral, 0, None, closed="left")],
        "batch_size": [Interval(Integral, 1, None, closed="left")],
        "t_end": [Interval(Real, 0, None, closed="neither")],
        "dt": [Interval(Real, 0, None, closed="neither")],
        "certifier": [HasMethods(["fit", "get_params"]), None],
        "device": [str, torch.device],
        "verbose": [Interval(Integral, 0, None, closed="left"), "boolean"],
    }

    def __init__(self, *, dim, hidden_sizes=(64, 64), n_outputs=8, activation="tanh",
                 eps=0.01, r_rows=None, norm="l2", random_state=None,
                 dtype=torch.float64, training_dtype=torch.float32, n_rounds=3, n_iter=1500,
                 lr=1e-2, level_quantile=0.98, margin=0.5, loss_weights=(1.0, 10.0, 0.1, 3.0),
                 n_samples=4000, n_backward=100, n_collocation=1000, batch_size=2000,
                 t_end=30.0, dt=0.02, certifier=None, device="cpu", verbose=0):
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
        self.training_dtype = training_dtype
        self.n_rounds = n_rounds
        self.n_iter = n_iter
        self.lr = lr
        self.level_quantile = level_quantile
        self.margin = margin
        self.loss_weights = loss_weights
        self.n_samples = n_samples
        self.n_backward = n_backward
        self.n_collocation = n_collocation
        self.batch_size = batch_size
        self.t_end = t_end
        self.dt = dt
        self.certifier = certifier
        self.device = device
        self.verbose = verbose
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

    def fit(self, system, domain=None):
        """Train the weights so that a certified sublevel set approaches the ROA.

        States uniform in the domain are simulated (RK4): ``J``, the cost to go
        ``int |x(t)|^2 dt``, is finite for those that converge to the origin
        without leaving the domain, and tends to infinity at the boundary of the
        region of attraction. As many states again are drawn about those near
        that boundary; ``n_backward`` trajectories integrated backward in time
        from converging states, which run out towards the boundary, add their
        states with the cost to go accumulated along them; and a frame of states
        just outside the domain is labelled outside. Each round runs ``n_iter``
        Adam steps (minibatches, a cosine learning rate; in ``training_dtype``)
        on four terms: the squared error of ``log V`` to
        ``log(J / j0)`` (``j0`` the ``level_quantile`` of ``J``); ``V >= 1.15`` on
        the states that do not converge or have ``J > 1.15 j0``; the relative
        residual of ``Vdot = -|x|^2 / j0`` (the equation ``J / j0`` solves); and
        ``Vdot <= -margin |x|^2 / j0`` below 1.3 times the target level, on fresh
        collocation states of which half lie near that level and a tenth near
        the origin. Then the round's ``certifier`` certifies ``V``; the
        counterexamples of its rejected levels (with a cloud of states around
        each) and the states with ``Vdot >= 0`` inside the target level are
        simulated and added to the training states. The weights of the round
        with the largest certified share of the simulated region are kept.

        Training is a heuristic and proves nothing. Certify the result with
        :class:`~roacert.ROACertifier` (see :doc:`/certificate`): its
        counterexamples are exact, its certified level holds at its confidence.
        That the certified set lies in the domain is not part of the
        certificate: check it, as ``benchmarks/suites/neural_roa.py`` does.

        Parameters
        ----------
        system : callable with int attribute ``dim``
        domain : array-like of shape (2, dim) or None, default=None
            Lower and upper corners of the box of training states; the target
            set is the part of the region of attraction whose trajectories stay
            in it. None: a box
            from simulation (states uniform in ``[-1, 1]^dim``; while the
            converging ones reach within 10% of the box's edge the box is doubled,
            at most 6 times; the domain is their bounding box grown by 25%).

        Returns
        -------
        self : NeuralLyapunov
        """
        import pandas as pd

        from roacert import BisectionSearch, LangevinSampler, ROACertifier
        from roacert.lyapunov._training import train_rounds
        from roacert.lyapunov._zubov import default_domain

        self._validate_params()
        if int(system.dim) != int(self.dim):
            raise ValueError(f"system.dim = {system.dim} but the candidate has dim = "
                             f"{self.dim}")
        weights = tuple(float(w) for w in self.loss_weights)
        if len(weights) != 4:
            raise ValueError(f"loss_weights needs 4 values, got {self.loss_weights!r}")
        rng = check_random_state(self.random_state)
        rng.randint(np.iinfo(np.int32).max)  # the seed of the initial weights
        gen = torch.Generator().manual_seed(int(rng.randint(np.iinfo(np.int32).max)))
        sim = dict(t_end=float(self.t_end), dt=float(self.dt))
        if domain is None:
            low, high = default_domain(system, gen, dtype=self.dtype, **sim)
        else:
            low, high = (torch.as_tensor(np.asarray(d, dtype=np.float64), dtype=self.dtype)
                         for d in np.asarray(domain, dtype=np.float64))
        self.domain_ = np.stack([low.numpy(), high.numpy()])
        sim["scale"] = float((high - low).abs().max()) / 2.0
        certifier = self.certifier
        if certifier is None:
            certifier = ROACertifier(sampler=LangevinSampler(n_chains=128, n_steps=150,
                                                             n_polish_steps=300),
                                     search=BisectionSearch(rtol=0.01), confirm=False,
                                     confidence=0.99)
        self.to(self.device)
        trained = self
        if self.training_dtype is not None and self.training_dtype != self.dtype:
            trained = copy.deepcopy(self).to(self.training_dtype)
        history, self.best_round_, weights_ = train_rounds(
            trained, system, low=low.to(self.device), high=high.to(self.device),
            n_samples=int(self.n_samples), n_backward=int(self.n_backward),
            n_collocation=int(self.n_collocation),
            batch_size=int(self.batch_size),
            n_rounds=int(self.n_rounds), n_iter=int(self.n_iter), lr=float(self.lr),
            level_quantile=float(self.level_quantile), margin=float(self.margin),
            weights=weights, sim=sim, certifier=certifier, generator=gen, verbose=self.verbose,
            dtype=self.dtype)
        self.load_state_dict(weights_)
        self.j0_ = trained.j0_
        self.history_ = pd.DataFrame(history)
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
    def homogeneity_degree(self):
        """V's local degree at the origin: 2 (``norm="l2"``) or 1 (``norm="l1"``)."""
        return 1 if self.norm == "l1" else 2

    @property
    def local_norm_matrix(self):
        """``C = [J; eps I + R^T R]`` with ``V(x) = |C x|_1 + O(|x|^2)`` (``norm="l1"`` only).

        ``phi(x) - phi(0) = J x + O(|x|^2)``, ``J`` the Jacobian of ``phi`` at 0
        (autograd), so ``V`` is the polyhedral norm ``|C x|_1`` to first order:
        the certifier covers the core with its logarithmic norm
        (:doc:`/certificate`). With ``norm="l2"`` there is no such method
        (``hasattr`` is False).

        Returns
        -------
        local_norm_matrix : callable
            Returns an ndarray of shape (n_outputs + dim, dim), float64.
        """
        if self.norm != "l1":
            raise AttributeError("an l2 NeuralLyapunov is locally quadratic: it has a "
                                 "Hessian at the origin, not a local norm")
        return self._local_norm_l1

    def _phi_jacobian(self):
        """The Jacobian of ``phi`` at the origin, ``(n_outputs, dim)`` (autograd)."""
        R = self.R
        x0 = torch.zeros(1, R.shape[1], dtype=R.dtype, device=R.device, requires_grad=True)
        return jacobian_rows(self.phi(x0).reshape(1, -1), x0)

    def _local_norm_l1(self):
        J = self._phi_jacobian()
        with torch.no_grad():
            C = torch.cat([J, self.gram_matrix()])
        return C.detach().cpu().numpy().astype(np.float64)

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
        J = self._phi_jacobian()
        with torch.no_grad():
            H = 2.0 * (J.T @ J + self.gram_matrix())
        return H.detach().cpu().numpy().astype(np.float64)
