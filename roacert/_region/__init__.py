"""The searched region: its geometry, its monitored quantity and how it is evaluated.

A :class:`Region` is what the sampler explores at one level ``rho``. It knows the
system and the candidate, nothing about statistics. Two formulations exist:

``"sublevel"`` (default, sound)
    The region is the star-shaped component ``{0 < V(x) <= rho}`` and the monitored
    quantity is the *decay ratio* ``q(x) = Vdot(x) / V(x)``. ``sup q < 0`` on the
    region is equivalent to ``Vdot < 0`` on ``{0 < V <= rho}`` (the Lyapunov
    decrease condition on the whole set) and, because the region grows with
    ``rho``, ``sup q`` is non-decreasing in ``rho``: bisection on ``rho`` is sound.
``"boundary"`` (the paper's, kept for reproduction)
    The region is the level set ``{V(x) = rho}`` and the monitored quantity is
    ``q(x) = Vdot(x)``. Negativity there proves invariance of the sublevel set but
    not decrease inside it, and the boundary maximum is not monotone in ``rho``.

Sampling happens in *whitened* coordinates ``y`` with ``x = y @ T.T``, where
``T = L^{-T}`` and ``L L^T`` is the Hessian of ``V`` at the origin divided by two,
so that ``V(x) ~ |y|^2`` near the origin and level sets look like spheres. This is a
fixed linear change of variables: it changes how fast chains move, not what they
search.

Closed-form paths. When the candidate exposes ``quadratic_form()`` (``V = x^T P x``,
e.g. :class:`~roacert.lyapunov.QuadraticLyapunov`) the retraction is an exact radial
scaling and ``grad Vdot = 2 P f + J_f^T (2 P x)`` needs one vector-Jacobian product
through ``f`` instead of a double backward pass. When the system also exposes
``linear_part()`` (``f = M x``, :class:`~roacert.systems.LinearSystem`), ``q`` is a
ratio of two quadratic forms in ``y`` and one step costs a single matrix product
for value, gradient, normal and retraction together: ``(batch, dim) x (dim, dim)``
with ``Wy`` when the whitening makes ``V = |y|^2`` (:attr:`Region.sphere`, the
default), ``(batch, dim) x (dim, 2 dim)`` with ``[Py | Wy]`` otherwise.
``structure="none"`` forces automatic differentiation (the reference, used by
the tests to check the closed forms). That general path differentiates ``Vdot``
only (the ratio's gradient is ``(grad Vdot - q grad V) / V`` with the ``grad V``
the Lie derivative already has) in the original coordinates, and maps both
gradients to whitened coordinates in one product; for a dense linear ``f`` and
quadratic ``V`` given as black boxes it runs ten ``N x N`` products per step (two
for the retraction's ``V``, three for ``f``, ``V`` and ``grad V``, three for the
second-order backward pass, two for the map back), ten times the whitened
linear-quadratic path's single product.

The region is assumed star-shaped with respect to the origin: along each ray the
first crossing of ``V = rho`` bounds the region. Along each start ray the value of
``V`` is checked to increase up to the crossing; a violation is counted in
:attr:`Region.n_non_star_rays`.

Modules: :mod:`~roacert._region._geometry` (:class:`Region`: levels, whitening,
projection, retraction, radial crossings, boundedness, core),
:mod:`~roacert._region._evaluation` (the three evaluation paths, one chosen when a
region is built), :mod:`~roacert._region._linearization` (Hessian at the origin,
:func:`preconditioner`, :func:`linearization_directions`) and
:mod:`~roacert._region._counterexample` (the float64 re-checks),
:mod:`~roacert._region._decrease` (the monitored decrease of a vector field or a
map, with the margin ``kappa``), :mod:`~roacert._region._domain` (state
constraints: the domain's geometry and containment) and
:mod:`~roacert._region._homogeneous` (the core of a candidate of local degree 1).
"""

from roacert._region._counterexample import CORE_RATE_RTOL
from roacert._region._domain import DOMAIN_MODES, Domain
from roacert._region._dtype import resolve_dtype
from roacert._region._geometry import ON_BOUNDARY, REGION_KINDS, STRUCTURES, Region
from roacert._region._homogeneous import degree_one_core, local_degree
from roacert._region._linearization import (
    SPHERE_TOL,
    _hessian_at_origin,
    linearization_directions,
    preconditioner,
)

__all__ = ["Region", "REGION_KINDS", "STRUCTURES", "linearization_directions",
           "preconditioner", "resolve_dtype", "CORE_RATE_RTOL", "ON_BOUNDARY", "SPHERE_TOL",
           "_hessian_at_origin", "Domain", "DOMAIN_MODES", "degree_one_core",
           "local_degree"]
