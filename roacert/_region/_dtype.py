"""Floating dtypes of a region and its tensors."""

from __future__ import annotations

import numpy as np
import torch

__all__ = ["float_tensor", "resolve_dtype"]


def resolve_dtype(dtype):
    """Return a torch floating dtype from a string or dtype."""
    if isinstance(dtype, torch.dtype):
        return dtype
    table = {"float64": torch.float64, "double": torch.float64, "float32": torch.float32,
             "float": torch.float32}
    try:
        return table[str(dtype)]
    except KeyError:
        raise ValueError(f"dtype must be 'float64' or 'float32', got {dtype!r}") from None


def float_tensor(a, dtype, device):
    """A fresh tensor of ``dtype`` on ``device`` holding the float64 values of ``a``."""
    return torch.tensor(np.array(a, dtype=float), dtype=dtype, device=device)
