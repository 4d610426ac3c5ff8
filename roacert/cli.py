"""The ``roacert`` command line.

Three commands:

``roacert demo``
    Certifies the reversed Van der Pol oscillator with the quadratic candidate of
    its linearization, prints the result and saves a figure (the README's main job).
``roacert certify SPEC``
    Certifies the system and candidate defined in the Python file ``SPEC``: it must
    define ``system`` (a callable with an int attribute ``dim``) and ``V``; it may
    define ``rho_low`` and ``rho_high`` (the search bracket) and ``certifier`` (a
    :class:`~roacert.ROACertifier` whose parameters the options then override). Only
    what is given overrides: an option left out, or a bracket end the spec leaves
    out, keeps the spec certifier's own value (``--seed`` defaults to the spec
    certifier's ``random_state``, else 0). Progress lines are the command line's
    own: on unless ``--quiet``, whatever the spec certifier's ``verbose``.
``roacert check RECORD SPEC``
    Says whether the certificate record ``RECORD`` (a JSON file of ``certify`` or
    ``ROACertifier.to_json``) is about the ``system`` and ``V`` of ``SPEC``, by their
    fingerprints (:func:`roacert.check_certificate`), and prints its level. Exit
    code 0 when they match and the level is positive, 1 when they match and no
    level was certified, 2 when they do not match (or on an input error).

Progress lines go to standard error; with ``--json`` standard output holds only
the JSON audit record of the certificate.

Exit codes: 0 when a positive level was certified, 1 when none was, 2 on a usage
or input error.

Errors are one line ``roacert: error: ...`` on standard error, exit code 2: usage
errors, roacert's own errors (:mod:`roacert.exceptions`) and any exception raised
while evaluating the spec's ``system`` or ``V`` (named with its type and text). Any
other exception is reported the same way, with its type and text, marked as
unexpected (possibly a bug in roacert). ``--debug``, or the environment variable
``ROACERT_DEBUG`` set to anything but ``""`` or ``0``, also prints the traceback.
"""

from __future__ import annotations

import argparse
import contextlib
import json
import math
import os
import runpy
import sys
import traceback
from numbers import Real
from pathlib import Path

__all__ = ["main", "build_parser"]

EXIT_CERTIFIED, EXIT_NOT_CERTIFIED, EXIT_ERROR = 0, 1, 2

_VDP_EXACT_RHO = 2.304478  # exact largest level of the linearization quadratic (mu = 1)


class CLIError(Exception):
    """A usage or input error: printed as one line, exit code 2."""


class _UserCodeError(CLIError):
    """An exception raised while evaluating the spec's system or candidate."""


# ----------------------------------------------------------------------------- helpers
def _build_certifier(args, base=None, rho_low=None, rho_high=None):
    """A certifier from a spec's own (or the default) and the command-line options."""
    from sklearn.base import clone

    from roacert import BisectionSearch, LangevinSampler, ROACertifier

    cert = clone(base) if base is not None else ROACertifier()
    # only what was given overrides the spec certifier's own parameters
    params = {"verbose": 0 if args.quiet else 1}
    if args.seed is not None:
        params["random_state"] = args.seed
    elif cert.get_params()["random_state"] is None:
        params["random_state"] = 0
    if args.confidence is not None:
        params["confidence"] = args.confidence
    if args.max_time is not None:
        params["max_time"] = args.max_time
    if args.looks is not None:
        params["looks"] = args.looks
    if getattr(args, "kappa", None) is not None:
        params["kappa"] = args.kappa
    if args.warm_start:
        params["warm_start"] = True
    if "max_time" in params and "max_time" not in cert.get_params():
        raise CLIError("--max-time needs a roacert with ROACertifier(max_time=...)")
    sampler = cert.get_params()["sampler"]
    sampler = clone(sampler) if sampler is not None else LangevinSampler()
    if args.device is not None:
        sampler.set_params(device=args.device)
    if args.chains is not None:
        sampler.set_params(n_chains=args.chains)
    params["sampler"] = sampler
    bracket = {name: value for name, value in (("rho_low", rho_low), ("rho_high", rho_high))
               if value is not None}
    if bracket:
        search = cert.get_params()["search"]
        search = clone(search) if search is not None else BisectionSearch()
        search.set_params(**bracket)
        params["search"] = search
    return cert.set_params(**params)


def _check_device(device):
    if device is None:
        return
    import torch

    try:
        dev = torch.device(device)
    except (RuntimeError, TypeError) as exc:
        raise CLIError(f"--device {device!r} is not a torch device ({exc})") from None
    if dev.type == "cuda" and not torch.cuda.is_available():
        raise CLIError(f"--device {device!r}: CUDA is not available on this machine")
    if dev.type == "cuda" and dev.index is not None and dev.index >= torch.cuda.device_count():
        raise CLIError(f"--device {device!r}: this machine has "
                       f"{torch.cuda.device_count()} CUDA device(s)")


def _fit(cert, system, V, spec=None):
    """Fit with the progress lines on standard error (stdout stays clean for --json).

    With ``spec`` (the path of the spec file), an exception other than roacert's own
    that was raised inside the spec's ``system`` or ``V`` (a frame of theirs, or of
    code in the spec file, is in its traceback) becomes a :class:`_UserCodeError`.
    """
    from roacert.exceptions import RoacertError

    with contextlib.redirect_stdout(sys.stderr):
        try:
            return cert.fit(system, V)
        except RoacertError:
            raise
        except Exception as exc:
            if spec is None or not _raised_in_user_code(exc, (system, V), spec):
                raise
            raise _UserCodeError(
                f"evaluating the spec's system or V failed: {_describe(exc)}") from exc


def _raised_in_user_code(exc, objects, spec):
    """Whether a frame of ``objects`` (as ``self`` or their code) or of ``spec`` raised."""
    spec = os.path.realpath(spec)
    codes = [getattr(obj, "__code__", None) for obj in objects]
    seen = set()
    while exc is not None and id(exc) not in seen:
        seen.add(id(exc))
        tb = exc.__traceback__
        while tb is not None:
            frame = tb.tb_frame
            code = frame.f_code
            if code in codes or os.path.realpath(code.co_filename) == spec:
                return True
            this = frame.f_locals.get("self", None)
            if this is not None and any(this is obj for obj in objects):
                return True
            tb = tb.tb_next
        exc = exc.__cause__ or exc.__context__
    return False


def _describe(exc):
    """``Type: text`` of an exception, on one line."""
    text = " ".join(str(exc).split())
    return f"{type(exc).__name__}: {text}" if text else type(exc).__name__


def _record(cert):
    """The audit record of a fitted certifier (``to_dict``), or a short summary."""
    if hasattr(cert, "to_dict"):
        return cert.to_dict()
    cr = cert.certificate_
    return {"certified_rho": cert.certified_rho_,
            "confidence": cr.confidence if cr is not None else None,
            "upper_bound": cr.upper_bound if cr is not None else None,
            "levels_tried": len(cert.results_), "fit_time_s": cert.fit_time_}


def _write_record(cert, path):
    text = json.dumps(_record(cert), indent=1)
    with open(path, "w", encoding="utf-8") as fh:
        fh.write(text)
    return path


def _summary_lines(cert, exact=None):
    rho = cert.certified_rho_
    cr = cert.certificate_
    lines = []
    if rho > 0:
        tail = f" (exact largest level {exact:g}, {rho / exact:.1%} of it)" if exact else ""
        lines.append(f"certified level rho = {rho:.6g}{tail}")
        if cr is not None:
            lines.append(f"upper {cr.confidence:g}-confidence bound of the monitored "
                         f"supremum: {cr.upper_bound:.5g} < 0 ({cr.tail.get('bound_method')})")
    else:
        lines.append("no level certified")
        last = cert.results_[-1] if cert.results_ else None
        if last is not None:
            lines.append(f"last level tried: rho = {last.rho:.6g}, {last.status}: {last.reason}")
    stopped = getattr(cert, "stopped_reason_", "converged")
    if stopped != "converged":
        lines.append(f"search ended: {stopped}")
    lines.append(f"{len(cert.results_)} levels tried in {cert.fit_time_:.1f} s")
    return lines


def _figure_2d(cert, V, path, title, roa_boundary=None, debug=False):
    """Draw the figure; on any failure warn on stderr and return None.

    The certificate and its record are already made: a figure that cannot be drawn
    (the spec's ``V`` failing on the plot's grid, say) must not turn a certified
    level into an error exit. What the drawing prints goes to stderr.
    """
    try:
        with contextlib.redirect_stdout(sys.stderr):
            return _draw_figure_2d(cert, path, title, roa_boundary)
    except Exception as exc:
        if debug:
            traceback.print_exception(exc, file=sys.stderr)
        print(f"roacert: warning: the figure could not be drawn ({_describe(exc)}); the "
              "certificate and its record stand", file=sys.stderr)
        return None


def _draw_figure_2d(cert, path, title, roa_boundary):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from roacert.plotting import plot_bisection, plot_certified_region

    fig, (ax0, ax1) = plt.subplots(1, 2, figsize=(11, 5))
    try:
        kw = {}
        if roa_boundary is not None:
            lo, hi = roa_boundary.min(axis=0), roa_boundary.max(axis=0)
            pad = 0.15 * (hi - lo)
            kw = {"xlim": (lo[0] - pad[0], hi[0] + pad[0]),
                  "ylim": (lo[1] - pad[1], hi[1] + pad[1])}
        plot_certified_region(cert, ax0, roa_boundary=roa_boundary, **kw)
        ax0.legend(loc="lower right", fontsize=8)
        ax0.set_title(title, fontsize=10)
        plot_bisection(cert, ax1)
        ax1.set_title("levels tried", fontsize=10)
        fig.tight_layout()
        fig.savefig(path, dpi=120)
    finally:
        plt.close(fig)
    return path


def _finish(cert, args, record_path, fig_path, exact=None):
    if args.json:
        print(json.dumps(_record(cert), indent=1))
    else:
        for line in _summary_lines(cert, exact):
            print(line)
        if fig_path:
            print(f"figure: {fig_path}")
        print(f"certificate record: {record_path}")
    return EXIT_CERTIFIED if cert.certified_rho_ > 0 else EXIT_NOT_CERTIFIED


def _out_dir(path):
    try:
        os.makedirs(path, exist_ok=True)
    except OSError as exc:
        raise CLIError(f"--out {path!r}: cannot create the folder ({exc})") from None
    return path


# ----------------------------------------------------------------------------- commands
def _demo(args):
    from roacert.lyapunov import QuadraticLyapunov
    from roacert.systems import VanDerPol

    _check_device(args.device)
    out = _out_dir(args.out)
    system = VanDerPol()
    V = QuadraticLyapunov.from_linearization(system)
    cert = _fit(_build_certifier(args), system, V)
    record_path = _write_record(cert, os.path.join(out, "roacert_demo_vdp.json"))
    fig_path = _figure_2d(cert, V, os.path.join(out, "roacert_demo_vdp.png"),
                          "Reversed Van der Pol: certified sublevel set",
                          roa_boundary=system.limit_cycle(), debug=_debug(args))
    return _finish(cert, args, record_path, fig_path, exact=_VDP_EXACT_RHO)


def _load_spec(path):
    p = Path(path)
    if not p.is_file():
        raise CLIError(f"SPEC {path!r} is not a file")
    try:
        # what the spec prints goes to standard error: stdout is the record with --json
        with contextlib.redirect_stdout(sys.stderr):
            ns = runpy.run_path(str(p), run_name="__roacert_spec__")
    except SystemExit as exc:
        raise CLIError(f"SPEC {path!r} called sys.exit({exc.code!r})") from None
    except Exception as exc:
        raise CLIError(f"SPEC {path!r} failed to run: {type(exc).__name__}: {exc}") from None
    missing = [name for name in ("system", "V") if name not in ns]
    if missing:
        raise CLIError(f"SPEC {path!r} must define `system` and `V`; missing: "
                       f"{', '.join(missing)}")
    if not callable(ns["system"]) or not callable(ns["V"]):
        raise CLIError(f"SPEC {path!r}: `system` and `V` must be callables")
    for name in ("rho_low", "rho_high"):
        value = ns.get(name)
        if value is not None and not (isinstance(value, Real) and not isinstance(value, bool)
                                      and math.isfinite(value) and value > 0):
            raise CLIError(f"SPEC {path!r}: `{name}` must be a positive number, got {value!r}")
    base = ns.get("certifier")
    if base is not None and not hasattr(base, "fit"):
        raise CLIError(f"SPEC {path!r}: `certifier` must be a ROACertifier")
    return ns


def _certify(args):
    _check_device(args.device)
    ns = _load_spec(args.spec)
    cert = _build_certifier(args, ns.get("certifier"), ns.get("rho_low"), ns.get("rho_high"))
    out = _out_dir(args.out)
    stem = Path(args.spec).stem
    cert = _fit(cert, ns["system"], ns["V"], spec=args.spec)
    record_path = _write_record(cert, os.path.join(out, f"{stem}_certificate.json"))
    fig_path = None
    if getattr(ns["system"], "dim", None) == 2 and not args.no_figure:
        fig_path = _figure_2d(cert, ns["V"], os.path.join(out, f"{stem}_roacert.png"),
                              f"{stem}: certified sublevel set", debug=_debug(args))
    return _finish(cert, args, record_path, fig_path)


def _check(args):
    from roacert import check_certificate, load_certificate

    if not Path(args.record).is_file():
        raise CLIError(f"RECORD {args.record!r} is not a file")
    if args.record.endswith(".py") and not args.spec.endswith(".py"):
        raise CLIError(f"RECORD {args.record!r} looks like a spec and SPEC {args.spec!r} "
                       "like a record: the order is `roacert check RECORD SPEC`")
    record = load_certificate(args.record)
    ns = _load_spec(args.spec)
    rho = check_certificate(record, ns["system"], ns["V"])
    print(f"{args.record} is about the system and V of {args.spec} (fingerprints match)")
    print(f"certified level rho = {rho:.6g} at confidence {record.get('confidence')}; "
          f"confirmed by a fresh run: {'yes' if record.get('confirmed') else 'no'}")
    return EXIT_CERTIFIED if rho > 0 else EXIT_NOT_CERTIFIED


# ----------------------------------------------------------------------------- parser
def _looks(text):
    if text == "auto":
        return text
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is neither an int nor 'auto'") from None
    if value < 1:
        raise argparse.ArgumentTypeError(f"looks must be >= 1, got {value}")
    return value


def _common(p, *, out_help):
    p.add_argument("--confidence", type=float, default=None,
                   help="confidence of each level's upper bound (default: the spec "
                        "certifier's, else 0.99)")
    p.add_argument("--seed", type=int, default=None,
                   help="random seed (default: a spec certifier's random_state, else 0)")
    p.add_argument("--device", default=None, help='torch device of the chains, e.g. "cuda"')
    p.add_argument("--max-time", type=float, default=None, dest="max_time",
                   help="wall-time budget in seconds; the best level so far is reported")
    p.add_argument("--chains", type=int, default=None,
                   help="number of Langevin chains (default: the spec certifier's, "
                        "else 1024)")
    p.add_argument("--looks", type=_looks, default=None,
                   help='sequential looks per level: an int >= 1 or "auto" (default: the '
                        "spec certifier's, else auto: 2 from 50 dimensions)")
    p.add_argument("--kappa", type=float, default=None,
                   help="margin of the decrease, >= 0: certify Vdot < -kappa V (a map: "
                        "V(F(x)) - V(x) < -kappa V(x)) (default: the spec certifier's, "
                        "else 0)")
    p.add_argument("--warm-start", action="store_true", dest="warm_start",
                   help="start part of each search level's chains from the previous "
                        "level's states (ROACertifier(warm_start=True))")
    p.add_argument("--out", default=".", help=out_help)
    p.add_argument("--json", action="store_true",
                   help="print the JSON audit record on standard output")
    p.add_argument("--quiet", action="store_true", help="no progress lines")
    p.add_argument("--debug", action="store_true",
                   help="also print the traceback of an error (or set ROACERT_DEBUG=1)")


def build_parser():
    """The argument parser of the ``roacert`` command.

    Returns
    -------
    parser : argparse.ArgumentParser
        Sub-commands ``demo``, ``certify`` and ``check``.
    """
    parser = argparse.ArgumentParser(
        prog="roacert",
        description="Statistical certification of regions of attraction.",
        epilog="exit codes: 0 certified, 1 not certified, 2 usage or input error")
    from roacert._version import __version__

    parser.add_argument("--version", action="version", version=f"roacert {__version__}")
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    demo = sub.add_parser("demo", help="certify reversed Van der Pol (the README's main job)")
    _common(demo, out_help="folder for the figure and the record (default .)")
    demo.set_defaults(func=_demo)

    cert = sub.add_parser("certify", help="certify the system and V defined in a Python file")
    cert.add_argument("spec", metavar="SPEC",
                      help="Python file defining `system` and `V` (optionally `rho_low`, "
                           "`rho_high`, `certifier`)")
    _common(cert, out_help="folder for the record (and a figure in 2-D) (default .)")
    cert.add_argument("--no-figure", action="store_true", help="do not draw a 2-D figure")
    cert.set_defaults(func=_certify)

    check = sub.add_parser("check", help="check that a certificate record is about the "
                                         "system and V of a spec file")
    check.add_argument("record", metavar="RECORD", help="certificate record (JSON file)")
    check.add_argument("spec", metavar="SPEC", help="Python file defining `system` and `V`")
    check.add_argument("--debug", action="store_true",
                       help="print the traceback of an error")
    check.set_defaults(func=_check)
    return parser


def _validate(args):
    if getattr(args, "confidence", None) is not None and not 0 < args.confidence < 1:
        raise CLIError(f"--confidence must lie in (0, 1), got {args.confidence}")
    if getattr(args, "kappa", None) is not None and not (math.isfinite(args.kappa)
                                                          and args.kappa >= 0):
        raise CLIError(f"--kappa must be a finite number >= 0, got {args.kappa}")
    if getattr(args, "max_time", None) is not None and not args.max_time > 0:
        raise CLIError(f"--max-time must be positive, got {args.max_time}")
    if getattr(args, "chains", None) is not None and args.chains < 80:
        raise CLIError(f"--chains must be at least 80 (10 blocks of 8 chains, the fewest "
                       f"block maxima a tail fit accepts), got {args.chains}")


def main(argv=None):
    """Entry point of the ``roacert`` console script.

    Parameters
    ----------
    argv : list of str, default=None
        Arguments without the program name; ``sys.argv[1:]`` when ``None``.

    Returns
    -------
    code : int
        0 certified, 1 not certified, 2 usage or input error.
    """
    parser = build_parser()
    try:
        args = parser.parse_args(argv)
    except SystemExit as exc:  # argparse: --help / --version exit 0, errors exit 2
        return EXIT_ERROR if exc.code else 0
    from roacert.exceptions import RoacertError

    try:
        _validate(args)
        return args.func(args)
    except KeyboardInterrupt:
        print("roacert: interrupted", file=sys.stderr)
        return 130
    except CLIError as exc:
        error, message = exc, " ".join(str(exc).split())
        if isinstance(exc, _UserCodeError) and not _debug(args):
            message += " (--debug shows the traceback)"
    except (RoacertError, ValueError, TypeError) as exc:
        error, message = exc, _describe(exc)
    except Exception as exc:  # not an input error we know of: say so, never silently
        error, message = exc, (f"{_describe(exc)} (unexpected: possibly a bug in roacert"
                               f"{'' if _debug(args) else '; --debug shows the traceback'})")
    if _debug(args):
        traceback.print_exception(error, file=sys.stderr)
    print(f"roacert: error: {message}", file=sys.stderr)
    return EXIT_ERROR


def _debug(args):
    """``--debug`` given, or ``ROACERT_DEBUG`` set to anything but ``""`` or ``0``."""
    return bool(getattr(args, "debug", False)) or os.environ.get(
        "ROACERT_DEBUG", "") not in ("", "0")


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
