"""Counterexample-guided training of a candidate towards the region of attraction.

Each round trains ``V`` on simulated labels (:mod:`roacert.lyapunov._zubov`),
certifies it, and adds the states that refuted a level (and the states of
``Vdot >= 0`` found inside the target level) to the training set. The labels,
the certification and the screening run in the candidate's precision; the Adam
steps may run on a copy in a lower one (float32 halves their time on a CPU).
"""

from __future__ import annotations

import copy
import time

import numpy as np
import torch
from sklearn.base import clone

from roacert.lyapunov._lie import lie_derivative
from roacert.lyapunov._zubov import (
    backward_samples,
    level_losses,
    sample_box,
    simulate_cost,
)

__all__ = ["train_rounds"]

# states drawn around each counterexample, and their spread (share of the domain width)
_CLOUD, _CLOUD_SPREAD = 16, 0.02
# random states screened for Vdot >= 0 inside the target level after each round (at
# most; 5 per training state below that)
_N_SCREEN = 10000
# the frame of states outside the domain (labelled outside): its width, as a share of
# the domain's, and its number of states per labelled state
_FRAME_WIDTH, _FRAME_SHARE = 0.1, 0.1
# the decrease and Zubov terms apply to the states with V below this multiple of the
# target level; half of each iteration's collocation states have V between
# _BAND[0] and _BAND[1] times the target level (the rest uniform in the domain)
_DECREASE_UP_TO, _BAND = 1.3, (0.6, 1.3)
_NEAR_ORIGIN = 0.1
# labelled states added near the boundary (a share of n_samples), drawn about the
# states with J / j0 above _NEAR_J and the non-converging states next to converging ones
# (Gaussian, spread _CLOUD_SPREAD of the domain width)
_NEAR_SHARE, _NEAR_J = 1.0, 0.5
# the outside term asks V >= _OUT_LEVEL of the states that do not converge and of
# those with J / j0 above it (the fit term takes the others)
_OUT_LEVEL = 1.15
# backward trajectories record states up to this multiple of j0 (those above
# _OUT_LEVEL are asked V >= _OUT_LEVEL, like the states that do not converge)
_BACKWARD_J = 1.5


def _label(system, X, sim, box):
    conv, cost = simulate_cost(system, X, box=box, **sim)
    return conv, cost


def _certify(certifier, system, V, seed):
    cert = clone(certifier).set_params(random_state=seed).fit(system, V)
    bad = [r.counterexample for r in cert.results_ if r.counterexample is not None]
    return cert.certified_rho_, bad


def _frame(low, high, n, generator, dtype):
    """``n`` states in the box grown by ``_FRAME_WIDTH`` but outside ``[low, high]``."""
    pad = _FRAME_WIDTH * (high - low)
    Y = sample_box(low - pad, high + pad, 4 * n, generator, dtype)
    out = ((Y < low) | (Y > high)).any(1)
    return Y[out][:n]


def _collocation(V, low, high, n, level, generator, dtype):
    """``n`` states: half with ``V`` in the band about ``level``, a share
    ``_NEAR_ORIGIN`` scaled towards the origin (log-uniformly, down to 1%), the rest
    uniform."""
    C = sample_box(low, high, 4 * n, generator, dtype)
    with torch.no_grad():
        v = V(C.to(V.R.dtype)).to(dtype)
    band = C[(v >= _BAND[0] * level) & (v <= _BAND[1] * level)][: n // 2]
    n_core = int(_NEAR_ORIGIN * n)
    shrink = 10.0 ** (-2.0 * torch.rand(n_core, 1, generator=generator, dtype=dtype))
    core = C[-n_core:] * shrink.to(C.device) if n_core else C[:0]
    return torch.cat([band, core, C[: n - len(band) - n_core]])


def _near_boundary(X, conv, jn, n, width, generator):
    """``n`` states about the labelled states near the boundary of the converging set."""
    seeds = X[conv & (jn > _NEAR_J)]
    if (~conv).any():
        spacing = float(width.prod() / len(X)) ** (1.0 / len(width))
        div = X[~conv]
        near = torch.cdist(div, X[conv]).min(1).values < 2.0 * spacing
        seeds = torch.cat([seeds, div[near]])
    if not len(seeds):
        return X[:0]
    pick = torch.randint(0, len(seeds), (n,), generator=generator).to(X.device)
    noise = torch.randn(n, X.shape[1], generator=generator, dtype=X.dtype).to(X.device)
    return seeds[pick] + _CLOUD_SPREAD * width * noise


def train_rounds(V, system, *, low, high, n_samples, n_backward, n_collocation, batch_size,
                 n_rounds, n_iter, lr, level_quantile, margin, weights, sim, certifier,
                 generator, verbose, dtype):
    """Train ``V`` in place; return ``history`` (a list of dicts), the best round and
    its weights.

    ``V`` holds the weights of the Adam steps; ``dtype`` (that of ``low`` and
    ``high``) is the precision of the labels, and of the copies of ``V`` that are
    certified and screened.
    """
    train_dtype = V.R.dtype
    low, high = low.to(dtype), high.to(dtype)
    box = (low, high)
    width = high - low
    X = sample_box(low, high, n_samples, generator, dtype)
    conv, cost = _label(system, X, sim, box)
    if not conv.any():
        raise ValueError("no simulated state of the domain converged to the origin")
    j0 = float(torch.quantile(cost[conv], float(level_quantile)))
    N = _near_boundary(X, conv, cost / j0, int(_NEAR_SHARE * n_samples), width, generator)
    c_new, j_new = _label(system, N, sim, box)
    X, conv, cost = torch.cat([X, N]), torch.cat([conv, c_new]), torch.cat([cost, j_new])
    if n_backward:
        starts = conv.nonzero().squeeze(1)
        starts = starts[torch.randperm(len(starts), generator=generator)[:n_backward]]
        B, j_back = backward_samples(system, X[starts], cost[starts], _BACKWARD_J * j0, low,
                                     high, t_end=sim["t_end"], dt=sim["dt"])
        X, cost = torch.cat([X, B]), torch.cat([cost, j_back])
        conv = torch.cat([conv, torch.ones(len(B), dtype=torch.bool, device=conv.device)])
    V.j0_ = j0
    F = _frame(low, high, max(1, int(_FRAME_SHARE * n_samples)), generator, dtype)
    X = torch.cat([X, F])
    conv = torch.cat([conv, torch.zeros(len(F), dtype=torch.bool, device=conv.device)])
    cost = torch.cat([cost, torch.full((len(F),), float("inf"), dtype=dtype,
                                       device=cost.device)])
    test = sample_box(low, high, min(_N_SCREEN, 5 * int(n_samples)), generator, dtype)
    test_conv, _ = _label(system, test, sim, box)
    history, best = [], (-1.0, None, None)
    opt = torch.optim.Adam(V.parameters(), lr=lr)
    n_total = max(1, int(n_rounds) * int(n_iter))
    sched = torch.optim.lr_scheduler.LambdaLR(  # cosine from lr to lr / 10
        opt, lambda k: 0.1 + 0.45 * (1.0 + np.cos(np.pi * min(k, n_total) / n_total)))
    t0 = time.perf_counter()
    level = 1.0
    for rnd in range(int(n_rounds)):
        t_round = time.perf_counter()
        for it in range(int(n_iter)):
            C = _collocation(V, low, high, n_collocation, level, generator, dtype)
            idx = torch.randint(0, len(X), (min(int(batch_size), len(X)),),
                                generator=generator).to(X.device)
            XB, costB = X[idx], cost[idx]
            XC = torch.cat([XB, C])
            with torch.no_grad():
                fx = system(XC).to(train_dtype)
                XC = XC.to(train_dtype)
                v_all = V(XC).to(dtype)
            high_j = costB / j0 > _OUT_LEVEL
            j_target = torch.cat([torch.where(high_j, float("inf"), costB / j0),
                                  torch.full((len(C),), float("inf"), dtype=dtype,
                                             device=C.device)])
            out_mask = torch.cat([high_j, torch.zeros(len(C), dtype=torch.bool,
                                                      device=C.device)])
            dec_mask = (v_all <= _DECREASE_UP_TO * level) & ~out_mask
            fit, out, zub, dec, _, _ = level_losses(V, XC, fx, j_target.to(train_dtype),
                                                    out_mask, dec_mask, j0, margin,
                                                    _OUT_LEVEL)
            loss = weights[0] * fit + weights[1] * out + weights[2] * zub + weights[3] * dec
            opt.zero_grad()
            loss.backward()
            opt.step()
            sched.step()
            if verbose > 1 and it % 250 == 0:
                print(f"[NeuralLyapunov]   iteration {it}: loss={float(loss):.4g} (fit "
                      f"{float(fit):.3g}, outside {float(out):.3g}, zubov {float(zub):.3g}, "
                      f"decrease {float(dec):.3g})", flush=True)
        V_eval = copy.deepcopy(V).to(dtype)
        with torch.no_grad():
            v_lab = V_eval(X)
            level = float(v_lab[~conv].min()) if (~conv).any() else float(v_lab.max())
        t_train = time.perf_counter() - t_round
        seed = int(torch.randint(0, 2**31 - 1, (1,), generator=generator))
        rho, bad = _certify(certifier, system, V_eval, seed)
        vt, vdot = lie_derivative(system, V_eval, test)
        in_set = vt <= rho
        share = float((in_set & test_conv).sum()) / max(int(test_conv.sum()), 1)
        wrong = int((in_set & ~test_conv).sum())
        screen = test[(vt <= level) & (vdot >= 0)][:500]
        new = [screen]
        if bad:
            B = torch.as_tensor(np.asarray(bad), dtype=dtype, device=X.device)
            cloud = B.repeat_interleave(_CLOUD, 0)
            cloud = cloud + _CLOUD_SPREAD * width * torch.randn(
                cloud.shape, generator=generator, dtype=dtype).to(cloud.device)
            new += [B, cloud]
        new = torch.cat(new)
        if len(new):
            c_new, j_new = _label(system, new, sim, box)
            X, conv, cost = (torch.cat([X, new]), torch.cat([conv, c_new]),
                             torch.cat([cost, j_new]))
        row = {"round": rnd, "loss": float(loss.detach()), "fit": float(fit.detach()),
               "outside": float(out.detach()), "zubov": float(zub.detach()),
               "decrease": float(dec.detach()), "rho_target": level, "certified_rho": rho,
               "certified_share": share, "certified_diverging": wrong,
               "n_counterexamples": len(bad), "n_screened": len(screen),
               "n_train": len(X), "train_s": t_train,
               "certify_s": time.perf_counter() - t_round - t_train,
               "time_s": time.perf_counter() - t0}
        history.append(row)
        if verbose:
            print(f"[NeuralLyapunov] round {rnd}: loss={row['loss']:.3g} "
                  f"(fit {row['fit']:.2g}, outside {row['outside']:.2g}, zubov "
                  f"{row['zubov']:.2g}, decrease {row['decrease']:.2g}) "
                  f"target={level:.4g} certified={rho:.4g} share={share:.4f} "
                  f"counterexamples={len(bad)} screened={len(screen)} "
                  f"(train {t_train:.1f} s, total {row['time_s']:.1f} s)", flush=True)
        if share > best[0]:
            best = (share, V_eval.state_dict(), rnd)
    return history, best[2], best[1]
