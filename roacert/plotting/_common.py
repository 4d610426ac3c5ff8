"""Shared pieces of the figures: axes, grids, candidate evaluation, input checks, colours."""

from __future__ import annotations

import numpy as np
import torch

_STATUS_COLORS = {"certified": "tab:green", "rejected": "tab:red", "inconclusive": "tab:orange"}
_BOUND_COLOR = "tab:red"
_ENDPOINT_COLOR = "tab:purple"


def _axes(ax, figsize=(5, 5)):
    if ax is None:
        import matplotlib.pyplot as plt

        _, ax = plt.subplots(figsize=figsize)
    return ax


def _grid(xlim, ylim, n_grid):
    xs = np.linspace(*xlim, n_grid)
    ys = np.linspace(*ylim, n_grid)
    return np.meshgrid(xs, ys)


def _eval_V(V, pts, chunk=200_000):
    # a torch module is evaluated where its parameters are (e.g. on a GPU) and in
    # their dtype (a float32 module refuses float64 input)
    params = V.parameters() if isinstance(V, torch.nn.Module) else iter(())
    first = next(params, None)
    device = first.device if first is not None else torch.device("cpu")
    dtype = first.dtype if first is not None and first.is_floating_point() else torch.float64
    out = []
    for i in range(0, pts.shape[0], chunk):
        x = torch.as_tensor(pts[i:i + chunk], dtype=dtype, device=device)
        with torch.no_grad():
            out.append(V(x).detach().cpu().numpy())
    return np.concatenate(out)


def _check_points(name, X, width=None):
    X = np.atleast_2d(np.asarray(X, dtype=float))
    if X.ndim != 2 or (width is not None and X.shape[1] != width):
        want = f"(n, {width})" if width is not None else "(n, dim)"
        raise ValueError(f"{name} must have shape {want}, got {X.shape}")
    return X


def _check_dims(dims, dim):
    try:
        i, j = (int(d) for d in dims)
    except (TypeError, ValueError):
        raise ValueError(f"dims must be a pair of coordinate indices, got {dims!r}") from None
    if i == j or not (0 <= i < dim and 0 <= j < dim):
        raise ValueError(f"dims must be two different indices in [0, {dim}), got {dims!r}")
    return i, j
