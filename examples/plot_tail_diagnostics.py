"""
Tail diagnostics: reading the extreme value fit behind a certificate
====================================================================

A level ``rho`` is certified when an upper confidence bound of the supremum of
the monitored quantity (``Vdot / V`` on ``{0 < V <= rho}``) is negative. The bound
comes from extreme value statistics: every independent Langevin chain reports one
value, the values are grouped into blocks, and the block maxima are modelled by a
generalised extreme value (GEV) law with a finite right endpoint. This example
shows how to look at that fit:

1. on a synthetic GEV sample whose endpoint is known, to learn what the
   diagnostics look like when the model is right;
2. on the chain values of a real level of the Van der Pol benchmark, where the
   GEV goodness-of-fit test rejects the model and the bound that does not need
   it (the order-statistic bound with the structural tail exponent) carries the
   certificate.

All panels come from :func:`roacert.plotting.plot_tail_diagnostics`; each also
exists alone (:func:`~roacert.plotting.plot_qq`, :func:`~roacert.plotting.plot_pp`,
:func:`~roacert.plotting.plot_tail_density`,
:func:`~roacert.plotting.plot_return_level`,
:func:`~roacert.plotting.plot_endpoint_profile`).
"""

# %%
# A sample with a known endpoint
# ------------------------------
# 64 block maxima from a GEV with shape ``xi = -0.5``, location 0 and scale 1:
# the right endpoint is ``mu - sigma / xi = 2``.
import matplotlib.pyplot as plt

from roacert import GEVTailEstimator, LangevinSampler, ROACertifier
from roacert.lyapunov import QuadraticLyapunov
from roacert.plotting import plot_endpoint_profile, plot_tail_diagnostics
from roacert.systems import VanDerPol
from roacert.tail import gev_rvs

maxima = gev_rvs(-0.5, 0.0, 1.0, size=64, random_state=0)
est = GEVTailEstimator(confidence=0.99, random_state=0).fit(maxima)
print(f"shape {est.shape_:.3f}, endpoint estimate {est.endpoint_:.3f} (true 2), "
      f"0.99 upper bound {est.upper_bound_:.3f} ({est.bound_method_}), "
      f"GOF p-value {est.gof_pvalue_:.2f}")

axes = plot_tail_diagnostics(maxima, est, threshold=None)
axes[0, 0].figure.suptitle("synthetic GEV sample, true endpoint 2")
axes[0, 0].figure.tight_layout()

# %%
# How to read the panels:
#
# * **QQ and PP plots**: the points should follow the diagonal and stay inside
#   the pointwise band of the order statistics under the fitted law. The band
#   ignores the uncertainty of the fitted parameters; the calibrated check is
#   the parametric-bootstrap goodness-of-fit p-value in the PP title.
# * **Density**: the fitted GEV density ends at the endpoint estimate (dashed);
#   the upper bound (solid red) sits to its right.
# * **Return level**: the level exceeded once in ``T`` blocks flattens out at
#   the endpoint as ``T`` grows, because ``xi < 0``: a finite supremum.
# * **Endpoint profile**: the profile deviance of the endpoint; the
#   profile-likelihood bound is where it crosses the chi-square cut. If the
#   Gumbel line (``xi = 0``, no endpoint) lay under the cut, no finite bound
#   could be stated from the fit alone.

# %%
# A real level: Van der Pol at ``rho = 2``
# ----------------------------------------
# :meth:`~roacert.ROACertifier.certify_level` tests one level; its
# :class:`~roacert.LevelResult` keeps the block maxima the tail estimator was
# fitted to. Refitting a :class:`~roacert.GEVTailEstimator` on them with the
# level's seed and the dimension of the searched set (2 here) gives back the
# certificate's bound exactly, and a fitted estimator to draw.
system = VanDerPol()
V = QuadraticLyapunov.from_linearization(system)
cert = ROACertifier(sampler=LangevinSampler(n_chains=512), random_state=1)
res = cert.certify_level(system, V, 2.0)
maxima = res.maxima
est = GEVTailEstimator(confidence=res.confidence, random_state=res.seed).fit(
    maxima, dimension=system.dim)
print(f"rho = 2: {res.status}, max observed {res.max_observed:.6g}, bound "
      f"{res.upper_bound:.6g} ({res.tail['bound_method']}), GOF p-value "
      f"{est.gof_pvalue_:.3f}; refit gives the same bound: "
      f"{est.upper_bound_ == res.upper_bound}")

axes = plot_tail_diagnostics(maxima, est)
axes[0, 0].figure.suptitle("Van der Pol, quadratic candidate, rho = 2")
axes[0, 0].figure.tight_layout()

# %%
# Here the chains are polished onto local maxima and then dithered, so their
# values crowd against the top: the QQ plot bends away from the band and the
# goodness-of-fit test rejects the GEV. The profile bound then does not count.
# The certificate rests on the order-statistic bound
# ``M_1 + r (M_1 - M_k)`` with the structural tail exponent ``(d + 1) / 2``,
# which does not assume a GEV: it holds for the non-degenerate maximum of a
# smooth function on a ``d``-dimensional set (paper, Section 3).
#
# The endpoint profile alone, on its own axes:
fig, ax = plt.subplots(figsize=(6, 4))
plot_endpoint_profile(maxima, est, ax)
ax.set_title("profile likelihood of the endpoint, rho = 2")
fig.tight_layout()
plt.show()
