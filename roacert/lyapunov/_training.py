"""Counterexample-guided training of a candidate towards the region of attraction.

Each round trains ``V`` on simulated labels (:mod:`roacert.lyapunov._zubov`),
certifies it, and adds the states that refuted a level (and the states of
``Vdot >= 0`` found inside the target level) to the training set.
"""

from __future__ import annotations

import copy
import time

import numpy as np
import torch
from sklearn.base import clone

from roacert.lyapunov._zubov import sample_box, simulate_cost, zubov_losses

__all__ = ["train_rounds"]

# states drawn around each counterexample, and their spread (share of the domain width)
_CLOUD, _CLOUD_SPREAD = 16, 0.02
# random states screened for Vdot >= 0 inside the target level after each round (at
# most; 5 per training state below that)
_N_SCREEN = 20000


def _labels(system, X, alpha, sim):
    conv, cost = simulate_cost(system, X, **sim)
    return conv, torch.where(conv, torch.tanh(alpha * cost), torch.ones_like(cost))


def _certify(certifier, system, V, seed):
    cert = clone(certifier).set_params(random_state=seed).fit(system, V)
    bad = [r.counterexample for r in cert.results_ if r.counterexample is not None]
    return cert.certified_rho_, bad


def train_rounds(V, system, *, low, high, n_samples, n_collocation, n_rounds, n_iter, lr,
                 alpha, margin, weights, sim, certifier, generator, verbose):
    """Train ``V`` in place; return ``history`` (a list of dicts) and the best round."""
    dtype = V.R.dtype
    low, high = low.to(dtype), high.to(dtype)
    width = high - low
    X = sample_box(low, high, n_samples, generator, dtype)
    conv, cost = simulate_cost(system, X, **sim)
    if not conv.any():
        raise ValueError("no simulated state of the domain converged to the origin")
    if alpha == "auto":  # 2 / (90% quantile of the cost to go of the converging states)
        alpha = 2.0 / float(torch.quantile(cost[conv], 0.9))
    w = torch.where(conv, torch.tanh(alpha * cost), torch.ones_like(cost))
    V.alpha_ = float(alpha)
    test = sample_box(low, high, min(_N_SCREEN, 5 * int(n_samples)), generator, dtype)
    test_conv, _ = simulate_cost(system, test, **sim)
    history, best = [], (-1.0, None, None)
    opt = torch.optim.Adam(V.parameters(), lr=lr)
    t0 = time.perf_counter()
    rho_target = None
    for rnd in range(int(n_rounds)):
        t_round = time.perf_counter()
        for _ in range(int(n_iter)):
            with torch.no_grad():
                v_all = V(X)
                rho_target = float(v_all[~conv].min()) if (~conv).any() else float(
                    v_all.max())
            C = sample_box(low, high, n_collocation, generator, dtype)
            XC = torch.cat([X, C])
            with torch.no_grad():
                vc = V(C)
            inside = torch.cat([conv & (v_all <= 1.05 * rho_target), vc <= 1.05 * rho_target])
            fit, zub, dec, _, _ = zubov_losses(V, system, XC, torch.cat([w, w.new_zeros(
                len(C))]), alpha, inside, margin, n_labelled=len(X))
            loss = weights[0] * fit + weights[1] * zub + weights[2] * dec
            opt.zero_grad()
            loss.backward()
            opt.step()
        t_train = time.perf_counter() - t_round
        seed = int(torch.randint(0, 2**31 - 1, (1,), generator=generator))
        rho, bad = _certify(certifier, system, V, seed)
        with torch.no_grad():
            vt = V(test)
        in_set = vt <= rho
        share = float((in_set & test_conv).sum()) / max(int(test_conv.sum()), 1)
        wrong = int((in_set & ~test_conv).sum())
        # states of Vdot >= 0 inside the target level
        S = test.detach().requires_grad_(True)
        vs = V(S)
        (g,) = torch.autograd.grad(vs.sum(), S)
        vdot = (g * system(test)).sum(1).detach()
        screen = test[(vt <= rho_target) & (vdot >= 0)][:500]
        new = [screen]
        if bad:
            B = torch.as_tensor(np.asarray(bad), dtype=dtype, device=X.device)
            cloud = B.repeat_interleave(_CLOUD, 0)
            cloud = cloud + _CLOUD_SPREAD * width * torch.randn(
                cloud.shape, generator=generator, dtype=dtype).to(cloud.device)
            new += [B, cloud]
        new = torch.cat(new)
        if len(new):
            c_new, w_new = _labels(system, new, alpha, sim)
            X, conv, w = torch.cat([X, new]), torch.cat([conv, c_new]), torch.cat([w, w_new])
        row = {"round": rnd, "loss": float(loss.detach()), "fit": float(fit.detach()),
               "zubov": float(zub.detach()),
               "decrease": float(dec.detach()), "rho_target": rho_target, "certified_rho": rho,
               "certified_share": share, "certified_diverging": wrong,
               "n_counterexamples": len(bad), "n_screened": len(screen),
               "n_train": len(X), "train_s": t_train,
               "certify_s": time.perf_counter() - t_round - t_train,
               "time_s": time.perf_counter() - t0}
        history.append(row)
        if verbose:
            print(f"[NeuralLyapunov] round {rnd}: loss={row['loss']:.3g} "
                  f"target={rho_target:.4g} certified={rho:.4g} share={share:.3f} "
                  f"counterexamples={len(bad)} screened={len(screen)} "
                  f"(train {t_train:.1f} s, total {row['time_s']:.1f} s)", flush=True)
        if share > best[0]:
            best = (share, copy.deepcopy(V.state_dict()), rnd)
    V.load_state_dict(best[1])
    return history, best[2]
