"""
Running the chains on a Dask cluster
====================================

The sampler runs its chains in chunks, each an independent batched run with its
own seed drawn before any chunk starts, and hands the chunks to
:class:`joblib.Parallel`. Moving a certification to a cluster is therefore a
change of joblib backend, not of code::

    with joblib.parallel_config(backend="dask"):
        cert = ROACertifier(sampler=sampler).fit(system, V)

and the result is the same, bit for bit, as with one process on the same
hardware and libraries. This example starts a small :class:`dask.distributed.LocalCluster`
(on a real cluster, connect a ``Client`` to its scheduler address instead),
certifies Van der Pol on it, and checks that the answer equals the serial one.

It needs the ``[dist]`` extra (``pip install "roacert[dist]"``); without Dask it
says so and stops.
"""

# %%
# Serial reference run
# --------------------
import importlib.util
import time
import warnings

import joblib
import matplotlib.pyplot as plt

from roacert import BisectionSearch, LangevinSampler, ROACertifier
from roacert.lyapunov import QuadraticLyapunov
from roacert.systems import VanDerPol

system = VanDerPol()
V = QuadraticLyapunov.from_linearization(system)
params = LangevinSampler().get_params()
if "chunk_size" not in params:  # pragma: no cover - an old roacert
    raise RuntimeError("this example needs a LangevinSampler with chunk_size / n_jobs")
# 4 chunks of 128 chains: the unit of work a Dask worker receives
sampler = LangevinSampler(n_chains=512, chunk_size=128)
search = BisectionSearch(rho_low=1.0, rho_high=4.0, rtol=0.02)

t0 = time.perf_counter()
serial = ROACertifier(sampler=sampler, search=search, random_state=0).fit(system, V)
t_serial = time.perf_counter() - t0
print(f"serial:  rho = {serial.certified_rho_:.6g} in {t_serial:.1f} s")

# %%
# The same certificate on a Dask cluster
# --------------------------------------
HAVE_DASK = importlib.util.find_spec("distributed") is not None
if not HAVE_DASK:
    print("dask.distributed is not installed: install the [dist] extra "
          '(pip install "roacert[dist]") to run this part. Nothing else to do.')
else:
    from dask.distributed import Client, LocalCluster

    # Two single-threaded workers in this process (``processes=False`` starts
    # fast); on a cluster use ``Client("tcp://scheduler:8786")``.
    with LocalCluster(n_workers=2, threads_per_worker=1, processes=False,
                      dashboard_address=None) as cluster, Client(cluster) as client:
        print(f"cluster with {len(client.scheduler_info()['workers'])} workers")
        # A level stops at its first counterexample: joblib then reports the
        # chunks it cancelled on purpose. Not a problem; silence that notice.
        warnings.filterwarnings("ignore", message=".*tasks .*cancelled", category=UserWarning)
        t0 = time.perf_counter()
        with joblib.parallel_config(backend="dask"):
            dist = ROACertifier(sampler=sampler, search=search, random_state=0).fit(system, V)
        t_dist = time.perf_counter() - t0
    print(f"dask:    rho = {dist.certified_rho_:.6g} in {t_dist:.1f} s")
    same = (dist.history_["upper_bound"].equals(serial.history_["upper_bound"])
            and dist.certified_rho_ == serial.certified_rho_)
    print("identical to the serial run:", same)

    # Both runs tried the same levels and computed the same bounds.
    fig, ax = plt.subplots(figsize=(6, 4))
    ax.plot(serial.history_["rho"], serial.history_["max_observed"], "o", ms=9,
            mfc="none", label="serial: max observed")
    ax.plot(dist.history_["rho"], dist.history_["max_observed"], "x", ms=7,
            label="dask: max observed")
    ax.axhline(0, color="k", lw=0.8)
    ax.set_xlabel(r"level $\rho$")
    ax.set_ylabel(r"largest $\dot V / V$ seen")
    ax.set_title(f"serial {t_serial:.1f} s vs Dask {t_dist:.1f} s (2 workers)")
    ax.legend()
    fig.tight_layout()
    plt.show()
