"""Certificates as records: JSON-serialisable audit trails that can be loaded and re-run.

A record holds everything needed to audit a certification and to reproduce it:
the certified level and its confidence, every level tried with its tail
statistics and coverage evidence, the parameters of every pipeline step, the
seed, the identity of the system and the candidate (class, ``repr`` and a SHA-256
fingerprint of their parameters), the versions of roacert and its numerical
dependencies, the device and the timing.

Non-finite floats are written as JSON's ``NaN`` / ``Infinity`` extensions, which
Python's :mod:`json` reads back.
"""

from __future__ import annotations

import hashlib
import importlib
import inspect
import json
import platform
from numbers import Integral, Real

import numpy as np
import torch

from roacert.systems._base import _TensorCache

__all__ = ["RECORD_FORMAT", "fingerprint", "load_certificate", "params_from_record",
           "params_to_record", "environment"]

#: Version of the record layout; bumped when keys change meaning.
RECORD_FORMAT = 1


# ---------------------------------------------------------------------- values
def to_jsonable(value):
    """Convert numpy / torch scalars and arrays (recursively) to plain Python."""
    if value is None or isinstance(value, (bool, str)):
        return value
    if isinstance(value, (np.bool_,)):
        return bool(value)
    if isinstance(value, Integral):
        return int(value)
    if isinstance(value, Real):
        return float(value)
    if isinstance(value, torch.Tensor):
        return value.detach().cpu().tolist()
    if isinstance(value, np.ndarray):
        return value.tolist()
    if isinstance(value, dict):
        return {str(k): to_jsonable(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [to_jsonable(v) for v in value]
    if isinstance(value, (torch.dtype, torch.device)):
        return str(value)
    return repr(value)


# ---------------------------------------------------------------------- identity
def _update_hash(h, obj, depth=0):
    if depth > 6:
        return
    if obj is None or isinstance(obj, (bool, Integral, Real, str)):
        h.update(repr(obj).encode())
        return
    if isinstance(obj, torch.Tensor):
        a = obj.detach().cpu().double().numpy()
        h.update(str(a.shape).encode())
        h.update(np.ascontiguousarray(a).tobytes())
        return
    if isinstance(obj, np.ndarray):
        a = np.ascontiguousarray(obj)
        h.update(str(a.shape).encode() + str(a.dtype).encode())
        h.update(a.tobytes())
        return
    if isinstance(obj, (list, tuple)):
        h.update(b"[")
        for item in obj:
            _update_hash(h, item, depth + 1)
        h.update(b"]")
        return
    if isinstance(obj, dict):
        for key in sorted(obj, key=str):
            h.update(str(key).encode())
            _update_hash(h, obj[key], depth + 1)
        return
    if isinstance(obj, torch.nn.Module):
        h.update(type(obj).__qualname__.encode())
        _update_hash(h, dict(obj.state_dict()), depth + 1)
        # submodules or functions stored beside the parameters
        _update_hash(h, {k: v for k, v in vars(obj).items() if not k.startswith("_")},
                     depth + 1)
        return
    if inspect.isfunction(obj) or inspect.ismethod(obj):
        code = obj.__code__
        h.update(obj.__qualname__.encode())
        h.update(code.co_code)
        h.update(repr(code.co_consts).encode())
        for cell in obj.__closure__ or ():
            try:
                _update_hash(h, cell.cell_contents, depth + 1)
            except ValueError:  # empty cell
                pass
        return
    if isinstance(obj, _TensorCache):  # its tensors are copies of the array
        _update_hash(h, obj.array, depth + 1)
        return
    h.update(f"{type(obj).__module__}.{type(obj).__qualname__}".encode())
    state = getattr(obj, "__dict__", None)
    if state is not None:
        _update_hash(h, {k: v for k, v in state.items() if not k.startswith("__")}, depth + 1)
    elif callable(obj):
        h.update(repr(obj).encode())


def fingerprint(obj):
    """SHA-256 fingerprint of a system or candidate and its parameters.

    The hash covers the class, every stored array or tensor (a
    :class:`torch.nn.Module`'s ``state_dict``) and number, and, for plain
    functions, their byte code, constants and closure values. Two objects with the
    same fingerprint compute the same function; the converse may fail (the same
    function written twice hashes differently), so a differing fingerprint only
    says "check", never "different".

    Parameters
    ----------
    obj : object
        A system, a candidate, or any callable.

    Returns
    -------
    digest : str
        Hexadecimal SHA-256 digest.
    """
    h = hashlib.sha256()
    _update_hash(h, obj)
    return h.hexdigest()


def describe(obj):
    """Class, ``repr`` and fingerprint of a system or candidate."""
    cls = type(obj)
    text = repr(obj)
    if len(text) > 500:
        text = text[:497] + "..."
    return {"class": f"{cls.__module__}.{cls.__qualname__}", "repr": text,
            "fingerprint": fingerprint(obj), "dim": to_jsonable(getattr(obj, "dim", None))}


def environment(device="cpu"):
    """Versions of roacert and its numerical stack, the platform and the device."""
    import scipy
    import sklearn

    from roacert._version import __version__

    env = {
        "roacert": __version__, "python": platform.python_version(),
        "numpy": np.__version__, "scipy": scipy.__version__, "sklearn": sklearn.__version__,
        "torch": torch.__version__, "platform": platform.platform(),
        "machine": platform.machine(), "torch_threads": torch.get_num_threads(),
        "device": str(device),
    }
    if str(device).startswith("cuda") and torch.cuda.is_available():
        env["device_name"] = torch.cuda.get_device_name(torch.device(device))
    return env


# ---------------------------------------------------------------------- parameters
def params_to_record(estimator):
    """Class path and parameters of an estimator, nested steps included."""
    cls = type(estimator)
    params = {}
    for key, value in estimator.get_params(deep=False).items():
        if hasattr(value, "get_params") and not isinstance(value, type):
            params[key] = params_to_record(value)
        elif key == "random_state" and value is not None and not isinstance(value, Integral):
            # a RandomState instance cannot be stored; its state is what it is now
            params[key] = {"unreproducible": repr(value)}
        else:
            params[key] = to_jsonable(value)
    return {"class": f"{cls.__module__}.{cls.__qualname__}", "params": params}


def _import(path):
    module, _, name = path.rpartition(".")
    if not (module == "roacert" or module.startswith("roacert.") or
            module.startswith("sklearn.")):
        raise ValueError(f"refusing to import {path!r} from a record: only roacert and "
                         "scikit-learn classes are rebuilt")
    return getattr(importlib.import_module(module), name)


def params_from_record(entry):
    """Rebuild an unfitted estimator from :func:`params_to_record`'s output."""
    cls = _import(entry["class"])
    params = {}
    for key, value in entry["params"].items():
        if isinstance(value, dict) and "class" in value and "params" in value:
            params[key] = params_from_record(value)
        elif isinstance(value, dict) and "unreproducible" in value:
            raise ValueError(
                f"the record's {key} was a RandomState instance ({value['unreproducible']}); "
                "it cannot be reproduced. Fit with an integer random_state.")
        elif isinstance(value, list):
            params[key] = tuple(value)
        else:
            params[key] = value
    return cls(**params)


def load_certificate(source):
    """Load a certificate record written by :meth:`ROACertifier.to_json`.

    Parameters
    ----------
    source : str or path-like
        A path to a JSON file, or the JSON text itself.

    Returns
    -------
    record : dict
        The record; pass it to :meth:`ROACertifier.from_record` to rebuild the
        certifier that produced it.
    """
    text = str(source)
    if not text.lstrip().startswith("{"):
        with open(source, encoding="utf-8") as fh:
            text = fh.read()
    record = json.loads(text)
    if not isinstance(record, dict) or record.get("kind") != "roacert.certificate":
        raise ValueError("not a roacert certificate record (missing kind='roacert.certificate')")
    if record.get("format", 0) > RECORD_FORMAT:
        raise ValueError(f"record format {record['format']} is newer than this roacert "
                         f"understands ({RECORD_FORMAT}); upgrade roacert")
    return record
