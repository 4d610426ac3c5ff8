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

import functools
import hashlib
import importlib
import inspect
import json
import os
import platform
import re
import types
from numbers import Integral, Number, Real

import numpy as np
import torch

from roacert.systems._base import _TensorCache

__all__ = ["RECORD_FORMAT", "fingerprint", "load_certificate", "params_from_record",
           "params_to_record", "environment"]

#: Version of the record layout; bumped when keys change meaning. Format 2: the
#: fingerprints hash tensors' dtypes, the submodules of modules, the code of user
#: classes and of wrapped functions, and leave out declared caches.
RECORD_FORMAT = 2

#: Top-level packages whose classes are identified by name: their code is the
#: library's (versioned in the record's environment), not the user's.
_LIBRARY_ROOTS = frozenset({"builtins", "abc", "collections", "functools", "typing",
                            "numbers", "numpy", "scipy", "sklearn", "torch", "pandas",
                            "roacert"})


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
#: Deepest nesting level below the fingerprinted object that is still hashed.
_MAX_DEPTH = 6

# " at 0x7f3a..." in a default repr: a memory address, different in every process
_ADDRESS = re.compile(r" at 0x[0-9a-fA-F]+")


def _stable_text(obj):
    """``str(obj)`` without memory addresses, so that it is the same in every process."""
    return _ADDRESS.sub("", str(obj))


def _code_text(code):
    """Byte code, names and constants of a code object and of the code nested in it.

    Deterministic across processes: nested code objects (functions, lambdas,
    comprehensions) are written out instead of their ``repr``, which holds an
    address, and frozenset constants (``x in {"a", "b"}``) are sorted, as their
    order follows the per-process string hash. File names and line numbers are
    left out: moving a spec file does not change what it computes.
    """
    consts = ", ".join(_const_text(c) for c in code.co_consts)
    return f"<code {code.co_name} {code.co_code.hex()} {code.co_names!r} ({consts})>"


def _const_text(const):
    if isinstance(const, types.CodeType):
        return _code_text(const)
    if isinstance(const, tuple):
        return "(" + ", ".join(_const_text(c) for c in const) + ")"
    if isinstance(const, frozenset):
        return "frozenset({" + ", ".join(sorted(_const_text(c) for c in const)) + "})"
    return repr(const)


def _global_names(code):
    """Names the code (and the code nested in it) looks up: globals and attributes."""
    names = set(code.co_names)
    for const in code.co_consts:
        if isinstance(const, types.CodeType):
            names |= _global_names(const)
    return names


def _update_function(h, func, depth, seen):
    code = func.__code__
    h.update(_code_text(code).encode())
    for cell in func.__closure__ or ():
        try:
            _update_hash(h, cell.cell_contents, depth + 1, seen)
        except ValueError:  # empty cell
            pass
    h.update(b"defaults")
    _update_hash(h, func.__defaults__, depth + 1, seen)
    _update_hash(h, func.__kwdefaults__, depth + 1, seen)
    # the module-level globals the code reads; names that are not there are
    # attributes (np.sin's "sin", hashed with the code's names) or builtins
    env = func.__globals__
    for name in sorted(_global_names(code)):
        if name in env:
            h.update(b"global " + name.encode())
            _update_hash(h, env[name], depth + 1, seen)


def _update_hash(h, obj, depth=0, seen=None):
    if depth > _MAX_DEPTH:
        return
    if seen is None:
        seen = {}  # id -> (function, depth it was hashed at), for this fingerprint only
    if obj is None or isinstance(obj, (bool, Number, str, bytes)):
        h.update(repr(obj).encode())
        return
    if isinstance(obj, (torch.dtype, torch.device)):
        h.update(str(obj).encode())
        return
    if isinstance(obj, torch.Tensor):
        t = obj.detach().cpu().contiguous()
        h.update(str(tuple(t.shape)).encode() + str(t.dtype).encode())
        if t.is_complex():
            t = torch.view_as_real(t)
        h.update(t.view(torch.uint8).numpy().tobytes() if t.numel() else b"")
        return
    if isinstance(obj, np.ndarray):
        a = np.ascontiguousarray(obj)
        h.update(str(a.shape).encode() + str(a.dtype).encode())
        h.update(a.tobytes())
        return
    if isinstance(obj, (list, tuple)):
        h.update(b"[")
        for item in obj:
            _update_hash(h, item, depth + 1, seen)
        h.update(b"]")
        return
    if isinstance(obj, dict):
        for key in sorted(obj, key=_stable_text):
            h.update(_stable_text(key).encode())
            _update_hash(h, obj[key], depth + 1, seen)
        return
    if isinstance(obj, (set, frozenset)):
        # iteration order follows the per-process string hash: sort the items' digests
        digests = []
        for item in obj:
            sub = hashlib.sha256()
            _update_hash(sub, item, depth + 1, dict(seen))
            digests.append(sub.digest())
        h.update(b"{" + b"".join(sorted(digests)) + b"}")
        return
    if isinstance(obj, types.ModuleType):  # by name: its contents are the library's
        h.update(b"module " + obj.__name__.encode())
        return
    if isinstance(obj, torch.nn.Module):
        h.update(type(obj).__qualname__.encode())
        _update_hash(h, dict(obj.state_dict()), depth + 1, seen)
        # every submodule's class, the code of user classes among them, and the
        # plain attributes (Softplus's beta, a user module's gain) or functions
        # stored beside the parameters
        for name, module in obj.named_modules():
            h.update(f"module {name}: {_class_name(module)}".encode())
            _update_user_classes(h, module, depth, seen)
            _update_hash(h, _instance_state(module, public=True), depth + 1, seen)
        return
    if inspect.isfunction(obj) or inspect.ismethod(obj):
        h.update(obj.__qualname__.encode())
        # a function met again (recursion, a helper used twice) is hashed once;
        # again only where it is now less deep, so more of it fits under the limit
        if not _first_visit(seen, obj, depth):
            h.update(b"<seen>")
            return
        if inspect.ismethod(obj):
            _update_hash(h, obj.__func__, depth, seen)
            h.update(b"bound to")
            _update_hash(h, obj.__self__, depth + 1, seen)
        else:
            _update_function(h, obj, depth, seen)
        return
    if isinstance(obj, (staticmethod, classmethod)):
        h.update(type(obj).__name__.encode())
        _update_hash(h, obj.__func__, depth + 1, seen)
        return
    if isinstance(obj, property):
        h.update(b"property")
        _update_hash(h, [obj.fget, obj.fset, obj.fdel], depth + 1, seen)
        return
    if isinstance(obj, functools.partial):
        h.update(b"functools.partial")
        _update_hash(h, [obj.func, obj.args, obj.keywords], depth + 1, seen)
        return
    if isinstance(obj, _TensorCache):  # its tensors are copies of the array
        _update_hash(h, obj.array, depth + 1, seen)
        return
    h.update(_class_name(obj).encode())
    name = getattr(obj, "__qualname__", None)
    if callable(obj) and isinstance(name, str):  # a class, a ufunc, a C function
        h.update(f" {getattr(obj, '__module__', None)}.{name}".encode())
    wrapped = getattr(obj, "__wrapped__", None)
    if callable(wrapped) and not isinstance(obj, type):  # functools.lru_cache, wraps
        h.update(b"wrapping")
        _update_hash(h, wrapped, depth + 1, seen)
    if not isinstance(obj, type):
        _update_user_classes(h, obj, depth, seen)
    state = _instance_state(obj)
    if state is not None:
        _update_hash(h, state, depth + 1, seen)
    elif callable(obj):
        h.update(_stable_text(repr(obj)).encode())


def _first_visit(seen, obj, depth):
    """Whether to hash ``obj`` now: not seen yet, or seen only deeper (recorded)."""
    first = seen.get(id(obj))
    if first is not None and first[1] <= depth:
        return False
    seen[id(obj)] = (obj, depth)
    return True


def _class_name(obj):
    return f"{type(obj).__module__}.{type(obj).__qualname__}"


def _instance_state(obj, public=False):
    """``obj.__dict__`` without dunder entries, declared caches or (``public``) ``_`` names.

    A class lists the attributes it fills lazily, whose values do not change what
    it computes, in ``_fingerprint_exclude`` (``VanDerPol``'s cached limit cycle).
    """
    state = getattr(obj, "__dict__", None)
    if state is None:
        return None
    if isinstance(obj, type):  # its attributes and methods, ``__call__`` included
        return {k: v for k, v in state.items()
                if not k.startswith("__") or inspect.isfunction(v)}
    skip = set(getattr(type(obj), "_fingerprint_exclude", ()))
    prefix = "_" if public else "__"
    return {k: v for k, v in state.items() if not k.startswith(prefix) and k not in skip}


def _update_user_classes(h, obj, depth, seen):
    """Hash the classes of ``obj``'s type (and bases) defined outside the libraries.

    Their methods are the user's code (a network's ``forward``, a system's
    ``__call__``): each class is hashed as an object, so its functions are
    hashed with their code and globals.
    """
    for cls in type(obj).__mro__:
        root = (getattr(cls, "__module__", None) or "").split(".")[0]
        if root in _LIBRARY_ROOTS:
            continue
        if not _first_visit(seen, cls, depth):
            h.update(b"<seen class>")
            continue
        h.update(b"class ")
        _update_hash(h, cls, depth + 1, seen)


def fingerprint(obj):
    """SHA-256 fingerprint of a system or candidate and its parameters.

    The hash is taken over the object and, recursively, what it holds, down to
    six levels of nesting (values nested deeper are left out):

    * numbers, strings, ``None``, torch dtypes and devices: their value;
      numpy arrays and torch tensors: their shape, dtype and every element
      (its bytes: complex parts and integers beyond 2**53 included);
      lists, tuples, dicts and sets: their items (dict keys and set items in an
      order that does not depend on the process);
    * a :class:`torch.nn.Module`: its class name, ``state_dict``, and each
      submodule's class name and public attributes;
    * an object whose class (or a base) is defined outside numpy, scipy,
      scikit-learn, torch, pandas, roacert and the standard library: also that
      class, as below, so the code of its methods (a ``forward``, a
      ``__call__``) counts;
    * a plain Python function: its qualified name, byte code, the names its
      code looks up (globals and attribute names, so ``torch.sin`` and
      ``torch.cos`` differ), its constants, the code of the functions, lambdas
      and comprehensions nested in it, its closure values, its default
      arguments, and the current values of the **module-level globals its code
      reads** (found by name in ``func.__globals__``; builtins are left out).
      Those values are hashed by the same rules, so a helper function it calls
      is hashed with its own code and globals; a function already hashed is
      not hashed again, so recursion terminates. A bound method: its function
      and the object it is bound to; a :func:`functools.partial`: its
      function, arguments and keywords; a wrapper with ``__wrapped__``
      (:func:`functools.lru_cache`, :func:`functools.wraps`): also the function
      it wraps;
    * a module: its name only (``np.sin`` is identified by the names ``np``
      -> ``numpy`` and ``sin``, not by numpy's code);
    * any other object: its class's name and the entries of its ``__dict__``
      but the caches its class declares in ``_fingerprint_exclude`` (a class:
      its qualified name and its class attributes, methods included); a callable
      without a ``__dict__`` (a C function) also by its ``repr``, memory
      addresses removed.

    The fingerprint is the same in every Python process for the same objects
    (no ``id`` or memory address enters it) and the same Python, numpy and
    torch versions (byte code changes between Python versions). It does *not*
    cover: the code of the libraries' classes (identified by name, their
    version is in the record's environment), attributes of modules a function reads
    (``params.mu`` after ``import params``), objects without a ``__dict__``
    beyond their class (C extension types, ``__slots__`` classes, random
    generators' states), the code of C extensions and of library modules,
    globals reached without naming them (``globals()[...]``, ``eval``), values
    nested deeper than six levels, files, environment variables or anything
    else read at run time. Within this scope, two objects with the same
    fingerprint compute the same function; outside it they may not. The
    converse may fail (the same function written twice hashes differently), so
    a differing fingerprint only says "check", never "different".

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
        elif callable(value) and not isinstance(value, type):
            # a function (a domain g) cannot be stored either: its repr names it
            params[key] = {"unreproducible": repr(value), "callable": True}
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
        elif isinstance(value, dict) and value.get("callable"):
            raise ValueError(
                f"the record's {key} was a function ({value['unreproducible']}); it cannot "
                f"be rebuilt from the record: set it again with set_params({key}=...).")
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
    where = "the JSON text"
    if os.path.exists(text) or not text.lstrip().startswith(("{", "[")):
        where = repr(text)
        with open(source, encoding="utf-8") as fh:
            text = fh.read()
    try:
        record = json.loads(text)
    except json.JSONDecodeError as exc:
        raise ValueError(f"{where} is not a roacert certificate record: it is not valid JSON "
                         f"({exc}); a truncated file?") from exc
    return check_record(record)


def check_certificate(record, system, V):
    """The certified level of a record, once it is shown to be about ``system`` and ``V``.

    A record states a level for the system and candidate it was fitted on; this
    compares their SHA-256 fingerprints (:func:`fingerprint`, stored by
    :meth:`ROACertifier.to_dict`) with those of ``system`` and ``V``, so that a
    certificate is never applied to another problem by mistake.

    Parameters
    ----------
    record : dict or str or path-like
        Output of :meth:`ROACertifier.to_dict`, or JSON text / a file from
        :meth:`ROACertifier.to_json`.
    system : callable with int attribute ``dim``
    V : callable

    Returns
    -------
    certified_rho : float
        The record's level: ``{V <= certified_rho}`` is the certified set (at the
        record's ``confidence``; see its ``confirmed`` and ``certificate``).

    Raises
    ------
    ValueError
        If the record is not a certificate record, has no fingerprint of the
        system or candidate (fingerprinting failed when it was written), or a
        fingerprint differs. Within the scope documented in :func:`fingerprint`
        equal fingerprints mean the same function; a differing one may also come
        from the same function written differently, or from another Python,
        numpy or torch version: refit then (:meth:`ROACertifier.from_record`).
    """
    record = check_record(record) if isinstance(record, dict) else load_certificate(record)
    if record.get("format", 0) < 2:
        raise ValueError(
            f"the record has format {record.get('format', 0)}: its fingerprints follow "
            "older rules, which missed tensors' dtypes, submodules' classes and the code "
            "of user classes, so they cannot be matched to this problem; refit "
            "(ROACertifier.from_record(record).fit(system, V))")
    for key, obj in (("system", system), ("candidate", V)):
        entry = record.get(key)
        stored = entry.get("fingerprint") if isinstance(entry, dict) else None
        if not isinstance(stored, str):
            why = entry.get("error") if isinstance(entry, dict) else None
            raise ValueError(f"the record has no fingerprint of its {key}"
                             + (f" ({why})" if why else "")
                             + ": it cannot be matched to this problem; refit instead")
        now = fingerprint(obj)
        if now != stored:
            raise ValueError(
                f"the record's {key} fingerprint {stored[:12]} differs from this {key}'s "
                f"{now[:12]} (the record's: {entry.get('repr', '?')}; this one: "
                f"{describe(obj)['repr']}): the certificate is about another {key}, or the "
                "same one written differently or under other library versions; refit "
                "(ROACertifier.from_record(record).fit(system, V))")
    return float(record["certified_rho"])


def check_record(record):
    """Validate a certificate record's kind and format; return it.

    Parameters
    ----------
    record : dict

    Returns
    -------
    record : dict

    Raises
    ------
    ValueError
        If it is not a roacert certificate record, its format is not a number
        >= 0, it is newer than this roacert understands, it has no ``params``, or
        its ``certified_rho`` is not a finite number >= 0.
    """
    if not isinstance(record, dict) or record.get("kind") != "roacert.certificate":
        raise ValueError("not a roacert certificate record (missing kind='roacert.certificate')")
    fmt = record.get("format", 0)
    if isinstance(fmt, bool) or not isinstance(fmt, (int, float)) or not fmt >= 0 \
            or not np.isfinite(fmt):
        raise ValueError(f"record format must be a number >= 0, got {fmt!r}")
    if fmt > RECORD_FORMAT:
        raise ValueError(f"record format {fmt} is newer than this roacert "
                         f"understands ({RECORD_FORMAT}); upgrade roacert")
    if not isinstance(record.get("params"), dict):
        raise ValueError("the certificate record has no 'params' mapping: it cannot rebuild "
                         "the certifier")
    rho = record.get("certified_rho")
    if isinstance(rho, bool) or not isinstance(rho, (int, float)) or not np.isfinite(rho) \
            or rho < 0:
        raise ValueError(f"the record's certified_rho must be a finite number >= 0, got "
                         f"{rho!r}")
    return record
