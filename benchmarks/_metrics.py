"""Machine-readable metrics of a benchmark run: one JSON object a line.

A suite calls :func:`emit` for every figure it prints; the runner opens the file
(``SUITE.metrics.jsonl`` next to the log), whose first line holds the environment
header, and the A/B mode reads it back with :func:`read`.
"""

import json
import math

_sink = None


def open_sink(path, header):
    """Start writing metrics to ``path`` (its first line: ``{"header": header}``)."""
    global _sink
    close_sink()
    _sink = open(path, "w")
    _sink.write(json.dumps({"header": header}) + "\n")
    _sink.flush()


def close_sink():
    global _sink
    if _sink is not None:
        _sink.close()
        _sink = None


def emit(name, value, unit=""):
    """Record one figure: ``name`` says what it is (configuration included), ``unit`` its unit.

    A value that is not finite (a bound that is infinite, a time of a task that did
    not run) is written as ``null``. Outside the runner this does nothing.
    """
    if _sink is None:
        return
    value = None if value is None else float(value)
    if value is not None and not math.isfinite(value):
        value = None
    _sink.write(json.dumps({"metric": name, "value": value, "unit": unit}) + "\n")
    _sink.flush()


def read(path):
    """``(header, records)`` of a metrics file, records as dicts in the order written."""
    header, records = None, []
    with open(path) as fh:
        for line in fh:
            d = json.loads(line)
            if "header" in d:
                header = d["header"]
            else:
                records.append(d)
    return header, records
