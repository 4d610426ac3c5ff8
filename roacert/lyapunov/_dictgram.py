"""Dictionary Gram-matrix candidates ``V(x) = z(x)^T Q z(x)`` (paper section IV-A)."""

from __future__ import annotations

import itertools
from numbers import Integral, Real

import numpy as np
import torch
from sklearn.base import BaseEstimator, _fit_context
from sklearn.utils import check_random_state
from sklearn.utils._param_validation import Interval, StrOptions
from sklearn.utils.validation import check_is_fitted

from roacert.exceptions import SystemShapeError
from roacert.lyapunov._quadratic import QuadraticLyapunov
from roacert.systems._base import _TensorCache

__all__ = ["DictGramLyapunov", "monomial_exponents"]

# Relative weight of the identity in Q = tau * S / trace(S), S = L L^T + jitter * I.
_JITTER = 1e-6
# Initial Gram block of the monomials of degree >= 2, relative to trace(P) / dim.
_INIT_HIGHER = 1e-2
# Default training radius, as a multiple of the linearization ellipsoid's radius.
_RADIUS_FACTOR = 1.25
# Level objective: training radius factor, share of states near the origin.
_LEVEL_RADIUS_FACTOR = 1.5
_NEAR_SHARE = 0.2
# Validation states (a multiple of n_samples) and number of iterates compared on them.
_VALIDATION_FACTOR = 4
_N_SNAPSHOTS = 20


def monomial_exponents(dim, degree):
    """Exponents of all monomials of total degree 1 to ``degree``.

    Graded order: the ``dim`` monomials of degree 1 (``x_1, ..., x_dim``)
    first, then degree 2, and so on; within a degree, lexicographic order of
    the sorted variable tuples (``itertools.combinations_with_replacement``).

    Parameters
    ----------
    dim : int
    degree : int

    Returns
    -------
    exponents : ndarray of shape (n_monomials, dim), dtype=int64
        ``n_monomials = C(dim + degree, degree) - 1``.
    """
    return _monomial_tree(dim, degree)[0]


def _monomial_tree(dim, degree):
    """Exponents plus, for every monomial of degree >= 2, a parent and a variable.

    Monomial ``(v_1 <= ... <= v_k)`` equals monomial ``(v_1, ..., v_{k-1})``
    times ``x_{v_k}``; ``parent`` indexes the former in the graded list.
    """
    tuples = []
    for k in range(1, degree + 1):
        tuples.extend(itertools.combinations_with_replacement(range(dim), k))
    index = {t: i for i, t in enumerate(tuples)}
    exps = np.zeros((len(tuples), dim), dtype=np.int64)
    for i, t in enumerate(tuples):
        for v in t:
            exps[i, v] += 1
    parent = np.array([index[t[:-1]] for t in tuples[dim:]], dtype=np.int64)
    last = np.array([t[-1] for t in tuples[dim:]], dtype=np.int64)
    return exps, parent, last


def _degree_blocks(parent, dim):
    """Sizes of the degree blocks of the monomials above degree 1 (host arithmetic)."""
    parent = np.asarray(parent.cpu() if isinstance(parent, torch.Tensor) else parent)
    sizes = []
    start, count, n_done = 0, dim, 0
    while n_done < parent.shape[0]:
        # Monomials of the next degree have parents among the previous degree's block.
        sel = (parent[n_done:] >= start) & (parent[n_done:] < start + count)
        n_next = int(sel.sum())
        sizes.append(n_next)
        start, count = start + count, n_next
        n_done += n_next
    return sizes


def _monomials(x, parent, last, blocks=None):
    """Evaluate the dictionary ``z(x)`` of :func:`monomial_exponents`, batched.

    ``blocks`` are the :func:`_degree_blocks` of ``parent`` (computed when None);
    passing them keeps the evaluation free of device-to-host reads.
    """
    if blocks is None:
        blocks = _degree_blocks(parent, x.shape[1])
    z = x
    n_done = 0
    for n_next in blocks:
        p = parent[n_done : n_done + n_next]
        v = last[n_done : n_done + n_next]
        z = torch.cat((z, z[:, p] * x[:, v]), dim=1)
        n_done += n_next
    return z


def _gram(L, jitter, tau):
    """Symmetric positive definite ``Q = tau * S / trace(S)``, ``S = L L^T + jitter I``."""
    L = torch.tril(L)
    S = L @ L.T
    S = S + (jitter * torch.trace(S).detach() / S.shape[0]) * torch.eye(
        S.shape[0], dtype=S.dtype, device=S.device
    )
    return tau * S / torch.trace(S)


def _level_gram(P, K, L):
    """``T^T blockdiag(P, L L^T + 1e-9 I) T`` with ``T = [[I, K], [0, I]]``."""
    dim, m_hi = K.shape
    eye_hi = torch.eye(m_hi, dtype=K.dtype, device=K.device)
    top = torch.cat((torch.eye(dim, dtype=K.dtype, device=K.device), K), dim=1)
    bottom = torch.cat((torch.zeros(m_hi, dim, dtype=K.dtype, device=K.device), eye_hi), dim=1)
    T = torch.cat((top, bottom), dim=0)
    Lt = torch.tril(L)
    D = torch.block_diag(P, Lt @ Lt.T + 1e-9 * eye_hi)
    return T.T @ D @ T


def _validation_states(system, parent, last, blocks, radius, dim, n, gen, dtype):
    """``z`` and ``dz/dt`` at ``n`` states: 80 % uniform in the ball, 20 % near 0."""
    n_uniform = max(1, int(round((1.0 - _NEAR_SHARE) * n)))
    d = torch.randn(n, dim, generator=gen, dtype=dtype)
    d = d / d.norm(dim=1, keepdim=True)
    r = radius * torch.rand(n, 1, generator=gen, dtype=dtype) ** (1.0 / dim)
    u = torch.rand(n - n_uniform, 1, generator=gen, dtype=dtype)
    r[n_uniform:] = radius * 10.0 ** (-3.0 + 2.0 * u)
    X = d * r
    with torch.no_grad():
        fx = system(X)
    z, w = torch.func.jvp(lambda y: _monomials(y, parent, last, blocks), (X,),
                          (fx.detach(),))
    return z.detach(), w.detach(), n_uniform


def _validated_level(Q, z, w, n_uniform):
    """(min V over states with Vdot >= 0, share of uniform states below it)."""
    zQ = z @ Q
    v = (zQ * z).sum(dim=1)
    vdot = 2.0 * (zQ * w).sum(dim=1)
    bad = vdot >= 0
    level = float(v[bad].min()) if bool(bad.any()) else float(v.max())
    return level, float((v[:n_uniform] <= level).to(v.dtype).mean())


def _linearization_level(system, P, n_dirs, generator, dtype):
    """Smallest level ``x^T P x`` where ``Vdot_P >= 0`` along random rays (inf if none).

    A coarse, sampled estimate of the level certified by the linearization
    quadratic; used only to set the scale of the training region.
    """
    from roacert.lyapunov._lie import lie_derivative

    dim = P.shape[0]
    Pt = torch.tensor(np.array(P), dtype=dtype)
    u = torch.randn(n_dirs, dim, generator=generator, dtype=dtype)
    u = u / torch.sqrt(((u @ Pt) * u).sum(dim=1, keepdim=True))  # u^T P u = 1
    s = torch.logspace(-3, 3, 241, dtype=dtype)  # steps of ~6 %
    x = (s[:, None, None] * u[None]).reshape(-1, dim)
    V = QuadraticLyapunov(P)
    with torch.no_grad():
        _, vdot = lie_derivative(system, V, x)
    bad = (vdot.detach() >= 0) | ~torch.isfinite(vdot.detach())
    bad = bad.reshape(s.shape[0], n_dirs).any(dim=1)
    if not bool(bad.any()):
        return float("inf")
    return float(s[int(torch.nonzero(bad)[0, 0])] ** 2)


class DictGramLyapunov(BaseEstimator):
    """Dictionary Gram-matrix Lyapunov candidate trained on the decrease condition.

    ``V(x) = z(x)^T Q z(x)`` where ``z(x)`` lists every monomial of the state
    of degree 1 to ``degree`` (no constant, so ``V(0) = 0``) and ``Q`` is
    symmetric positive definite by construction. ``fit`` trains ``Q`` by
    gradient descent (Adam) on one of two objectives:

    * ``objective="level"`` (default): maximise the sampled area of a sublevel
      set ``{V <= c}`` (``c`` trained too) under a penalty on the decrease
      condition inside it, ``- mean(s) + violation_weight * mean(max(0, Vdot / V
      + eps) s)`` with the soft indicator ``s = sigmoid((c - V) / (softness
      c))``. The quadratic part of ``V`` is held at the linearization
      quadratic, so ``Vdot < 0`` near the origin whatever the higher-order
      terms are.
    * ``objective="hinge"``: the paper's hinge loss of the strict decrease
      condition alone, ``mean(max(0, Vdot / V + eps))`` over sampled states
      (the hinge on ``Vdot + eps V``, divided by ``V > 0`` so that it is scale
      free). It does not push the level set outward.

    Parameters
    ----------
    degree : int, default=2
        Largest monomial degree in ``z``; ``V`` is then a polynomial of degree
        ``2 * degree``. The dictionary has ``C(dim + degree, degree) - 1``
        entries, so keep ``degree=1`` (a quadratic ``V``) in high dimension.
    objective : {"level", "hinge"}, default="level"
        Training loss, see above.
    eps : float, default=None
        Margin of the decrease condition ``Vdot + eps V <= 0``. None: 0 for
        ``objective="level"``, 0.1 for ``"hinge"``.
    n_samples : int, default=4096
        Training states, drawn once. ``"hinge"``: uniformly in the ball of
        radius ``sample_radius``. ``"level"``: 80 % uniformly in that ball
        (they measure the area), 20 % at log-uniform radii in
        ``[1e-3, 1e-1] * sample_radius`` (they see violations near the origin).
    sample_radius : float, default=None
        Radius of the training ball. None: a multiple (``1.25`` for
        ``"hinge"``, ``1.5`` for ``"level"``) of the largest radius of the
        ellipsoid ``{x^T P x <= rho_lin}``, where ``P`` solves the Lyapunov
        equation of the linearization and ``rho_lin`` is a ray-sampled
        estimate of the level that ``x^T P x`` certifies (``1`` if every ray
        decreases, as for a linear system). With ``"level"`` the trained set
        cannot outgrow this ball: if ``level_area_share_`` is close to 1,
        refit with a larger radius.
    violation_weight : float, default=300.0
        Weight of the decrease penalty of ``objective="level"``.
    softness : float, default=0.05
        Relative width of the soft indicator of ``objective="level"``.
    n_iter : int, default=1000
        Adam steps (full batch). Training stops early if the loss reaches 0.
    learning_rate : float, default=1e-2
    random_state : int, RandomState instance or None, default=None
        Seeds the training states (through a local ``torch.Generator``).
    dtype : torch.dtype, default=torch.float64
        Precision of training. Evaluation follows the dtype of its input.

    Attributes
    ----------
    Q_ : ndarray of shape (n_monomials, n_monomials)
        Fitted Gram matrix (float64, symmetric positive definite), read-only: assign
        a new array to change ``V``.
    exponents_ : ndarray of shape (n_monomials, dim)
        Exponents of the monomials in ``z``, see :func:`monomial_exponents`.
    dim_ : int
    sample_radius_ : float
        Radius of the training ball actually used.
    loss_curve_ : list of float
        Loss at each step, before the update.
    level_ : float
        ``"level"``: the validated level of the kept iterate, the smallest
        ``V`` over fresh validation states (``4 n_samples``, drawn like the
        training states) where ``Vdot >= 0`` (a sampled estimate, not a
        certificate). ``"hinge"``: nan.
    level_area_share_ : float
        ``"level"``: share of the uniform validation states with
        ``V <= level_``. Of 21 iterates (every ``n_iter / 20`` steps) the one
        with the largest share is kept. ``"hinge"``: nan.
    n_iter_ : int
        Steps run.

    See Also
    --------
    QuadraticLyapunov.from_linearization : The starting point of training.

    Notes
    -----
    Paper section IV-A fixes the form ``z^T Q z``, ``Q > 0``, and the hinge
    penalty on ``Vdot + eps V > 0``. It is silent on the rest; our choices:

    * ``Q = tau * S / trace(S)``, ``S = L L^T + 1e-6 (trace(L L^T) / m) I``
      with ``L`` lower triangular: positive definite for every ``L``, and of
      fixed trace ``tau``. The hinge loss is positively homogeneous in ``Q``,
      so without the trace fixed it would be minimised by shrinking ``Q``.
    * ``tau`` and the start: ``S`` starts at ``blockdiag(P, 0.01 trace(P) /
      dim * I)``, ``P`` from ``A^T P + P A = -I`` at the linearization, so
      training starts from the linearization candidate (up to small
      higher-order terms); ``tau = trace`` of that start.
    * The training states are drawn once and reused, so a step is a
      deterministic full-batch Adam step and ``fit`` is reproducible.

    ``objective="level"`` (our addition, not in the paper) parametrises
    ``Q = T^T blockdiag(P, L L^T + 1e-9 I) T`` with ``T = [[I, K], [0, I]]``:
    ``V = (x + K z_hi)^T P (x + K z_hi) + z_hi^T L L^T z_hi`` is positive
    definite for every ``K`` and ``L``, and its quadratic part is ``x^T P x``
    with ``A^T P + P A = -I``. ``K`` starts at 0, ``L L^T`` at ``0.01 trace(P) /
    dim * I``, ``c`` at ``rho_lin``.

    Neither loss maximises the certified level exactly; the fitted ``V`` is
    only a candidate, to be certified.

    Examples
    --------
    >>> from roacert.systems import VanDerPol
    >>> from roacert.lyapunov import DictGramLyapunov
    >>> V = DictGramLyapunov(n_iter=50, random_state=0).fit(VanDerPol())
    >>> V.Q_.shape
    (5, 5)
    """

    _parameter_constraints = {
        "degree": [Interval(Integral, 1, None, closed="left")],
        "objective": [StrOptions({"level", "hinge"})],
        "eps": [Interval(Real, 0, None, closed="left"), None],
        "n_samples": [Interval(Integral, 1, None, closed="left")],
        "sample_radius": [Interval(Real, 0, None, closed="neither"), None],
        "n_iter": [Interval(Integral, 1, None, closed="left")],
        "learning_rate": [Interval(Real, 0, None, closed="neither")],
        "violation_weight": [Interval(Real, 0, None, closed="left")],
        "softness": [Interval(Real, 0, None, closed="neither")],
        "random_state": ["random_state"],
        "dtype": [torch.dtype],
    }

    def __init__(
        self,
        *,
        degree=2,
        objective="level",
        eps=None,
        n_samples=4096,
        sample_radius=None,
        n_iter=1000,
        learning_rate=1e-2,
        violation_weight=300.0,
        softness=0.05,
        random_state=None,
        dtype=torch.float64,
    ):
        self.degree = degree
        self.objective = objective
        self.eps = eps
        self.n_samples = n_samples
        self.sample_radius = sample_radius
        self.n_iter = n_iter
        self.learning_rate = learning_rate
        self.violation_weight = violation_weight
        self.softness = softness
        self.random_state = random_state
        self.dtype = dtype

    @_fit_context(prefer_skip_nested_validation=True)
    def fit(self, system):
        """Train ``Q`` on the decrease condition along ``system``.

        Parameters
        ----------
        system : callable with attribute ``dim``
            The origin must be an equilibrium with a Hurwitz linearization.

        Returns
        -------
        self : DictGramLyapunov

        Raises
        ------
        NotAnEquilibriumError, NotLocallyStableError
            From the linearization step.
        """
        dtype = self.dtype
        P = QuadraticLyapunov.from_linearization(system).P
        dim = P.shape[0]
        exps, parent, last = _monomial_tree(dim, self.degree)
        m = exps.shape[0]
        rng = check_random_state(self.random_state)
        seed = int(rng.randint(np.iinfo(np.int32).max))
        gen = torch.Generator().manual_seed(seed)

        level = self.objective == "level"
        eps = float(self.eps) if self.eps is not None else (0.0 if level else 0.1)
        if self.sample_radius is None:
            rho_lin = _linearization_level(system, P, 256, gen, dtype)
            if not np.isfinite(rho_lin):
                rho_lin = 1.0
            factor = _LEVEL_RADIUS_FACTOR if level else _RADIUS_FACTOR
            radius = factor * float(np.sqrt(rho_lin / np.linalg.eigvalsh(P)[0]))
        else:
            radius = float(self.sample_radius)
            rho_lin = radius**2 * float(np.linalg.eigvalsh(P)[0]) / _LEVEL_RADIUS_FACTOR**2

        # Uniform states in the ball: Gaussian directions, radius ~ R U^(1/dim).
        n_uniform = self.n_samples
        if level:
            n_uniform = max(1, int(round((1.0 - _NEAR_SHARE) * self.n_samples)))
        d = torch.randn(self.n_samples, dim, generator=gen, dtype=dtype)
        d = d / d.norm(dim=1, keepdim=True)
        r = radius * torch.rand(self.n_samples, 1, generator=gen, dtype=dtype) ** (1.0 / dim)
        if level and n_uniform < self.n_samples:
            u = torch.rand(self.n_samples - n_uniform, 1, generator=gen, dtype=dtype)
            r[n_uniform:] = radius * 10.0 ** (-3.0 + 2.0 * u)
        X = d * r
        parent_t = torch.as_tensor(parent)
        last_t = torch.as_tensor(last)
        with torch.no_grad():
            fx = system(X)
        if not isinstance(fx, torch.Tensor) or fx.shape != X.shape:
            raise SystemShapeError(
                f"The system must map (batch, dim) = {tuple(X.shape)} tensors to the same "
                "shape."
            )
        # z(x) and its derivative along the flow, dz/dx f(x), once for all steps:
        # V = z^T Q z and Vdot = 2 z^T Q (dz/dx f).
        blocks = _degree_blocks(parent, dim)
        z, w = torch.func.jvp(lambda y: _monomials(y, parent_t, last_t, blocks), (X,),
                              (fx.detach(),))
        z, w = z.detach(), w.detach()

        loss_curve = []
        n_done = 0
        self.level_ = float("nan")
        self.level_area_share_ = float("nan")
        if level:
            Pt = torch.tensor(np.array(P), dtype=dtype)
            K = torch.zeros(dim, m - dim, dtype=dtype, requires_grad=True)
            L = torch.tensor(np.eye(m - dim) * np.sqrt(_INIT_HIGHER * np.trace(P) / dim),
                             dtype=dtype, requires_grad=True)
            logc = torch.tensor(float(np.log(rho_lin)), dtype=dtype, requires_grad=True)
            opt = torch.optim.Adam([K, L, logc], lr=self.learning_rate)

            def gram():
                return _level_gram(Pt, K, L)

            # Fresh, denser validation states: the iterate kept is the one whose
            # validated level (min V over validation states with Vdot >= 0) encloses
            # the most uniform validation states, so a thin violation region that
            # the training states missed does not go unnoticed.
            zv, wv, n_val = _validation_states(system, parent_t, last_t, blocks, radius, dim,
                                               _VALIDATION_FACTOR * self.n_samples, gen,
                                               dtype)
            every = max(1, self.n_iter // _N_SNAPSHOTS)
            best = None
            for it in range(self.n_iter + 1):
                Q = gram()
                if it % every == 0 or it == self.n_iter:
                    with torch.no_grad():
                        cand = _validated_level(Q, zv, wv, n_val)
                    if best is None or cand[1] > best[1]:
                        best = (cand[0], cand[1], Q.detach().clone())
                if it == self.n_iter:
                    break
                zQ = z @ Q
                v = (zQ * z).sum(dim=1)
                vdot = 2.0 * (zQ * w).sum(dim=1)
                c = torch.exp(logc)
                s = torch.sigmoid((c - v) / (self.softness * c))
                area = s[:n_uniform].mean()
                loss = -area + self.violation_weight * (torch.relu(vdot / v + eps) * s).mean()
                loss_curve.append(float(loss.detach()))
                opt.zero_grad()
                loss.backward()
                opt.step()
                n_done += 1
            self.level_, self.level_area_share_, Q = best
            Q = Q.to(torch.float64).cpu().numpy()
        else:
            S0 = np.eye(m) * (_INIT_HIGHER * np.trace(P) / dim)
            S0[:dim, :dim] = P
            tau = float(np.trace(S0))
            L = torch.tensor(np.linalg.cholesky(S0), dtype=dtype, requires_grad=True)
            opt = torch.optim.Adam([L], lr=self.learning_rate)
            for _ in range(self.n_iter):
                Q = _gram(L, _JITTER, tau)
                zQ = z @ Q
                v = (zQ * z).sum(dim=1)
                vdot = 2.0 * (zQ * w).sum(dim=1)
                # Hinge on the decay ratio: scale free, so states near the origin (where
                # the quadratic block alone decides) weigh as much as distant ones.
                loss = torch.relu(vdot / v + eps).mean()
                loss_curve.append(float(loss.detach()))
                if loss_curve[-1] == 0.0:
                    break
                opt.zero_grad()
                loss.backward()
                opt.step()
                n_done += 1
            with torch.no_grad():
                Q = _gram(L, _JITTER, tau).to(torch.float64).cpu().numpy()
        Q = 0.5 * (Q + Q.T)
        # Q_ is the cache's read-only array: an edit in place raises instead of
        # leaving V(x) on the old Q while hessian_at_origin reads the new one
        self._Q_cache = _TensorCache(Q)
        self.Q_ = self._Q_cache.array
        self.exponents_ = exps
        self.dim_ = dim
        self.sample_radius_ = radius
        self.loss_curve_ = loss_curve
        self.n_iter_ = n_done
        self._set_tree(parent, last)
        return self

    def _set_tree(self, parent, last):
        # the index arrays on the evaluation's device, cached like Q_ (no upload per
        # call), and the degree blocks on the host (no device read per call)
        self._tree = (_TensorCache(parent, dtype=torch.int64),
                      _TensorCache(last, dtype=torch.int64), _degree_blocks(parent, self.dim_))

    def __call__(self, x):
        """Evaluate ``V(x) = z(x)^T Q_ z(x)``.

        Parameters
        ----------
        x : torch.Tensor of shape (batch, dim)

        Returns
        -------
        v : torch.Tensor of shape (batch,)
            Same dtype and device as ``x``.
        """
        check_is_fitted(self, "Q_")
        if x.ndim != 2 or x.shape[1] != self.dim_:
            raise SystemShapeError(
                f"V expects states of shape (batch, {self.dim_}), got {tuple(x.shape)}."
            )
        cache = getattr(self, "_Q_cache", None)
        if cache is None or cache.array is not self.Q_:
            # Q_ was assigned anew (or this is a pickle of an older version): it is
            # the values V takes from now on, read-only like the fitted one
            self._Q_cache = cache = _TensorCache(self.Q_)
            self.Q_ = cache.array
        if len(getattr(self, "_tree", ())) != 3:  # a pickle of an older version
            self._set_tree(*_monomial_tree(self.dim_, self.degree)[1:])
        parent, last, blocks = self._tree
        z = _monomials(x, parent.get(x), last.get(x), blocks)
        return ((z @ cache.get(x)) * z).sum(dim=-1)

    def hessian_at_origin(self):
        """Hessian of ``V`` at the origin, ``2 Q_[:dim, :dim]``.

        Only the degree-1 block of ``z`` contributes second-order terms.

        Returns
        -------
        H : ndarray of shape (dim, dim)
        """
        check_is_fitted(self, "Q_")
        return 2.0 * np.array(self.Q_[: self.dim_, : self.dim_])
