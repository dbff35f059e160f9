"""Strict JSON: the one encoder of every JSON urdn prints or writes (``--json`` output, eval reports,
``metrics.jsonl``).

Python's ``json`` writes ``NaN`` and ``Infinity``, which are not JSON (RFC 8259) and break strict
parsers (``jq``, JavaScript, Go). Here a figure that does not exist or is not finite (NaN, ±inf,
as Python or numpy floats) is written as ``null``; numpy scalars and arrays become numbers and
lists, paths become strings, tuples lists; and the encoder runs with ``allow_nan=False``, so a
non-finite number that slipped past is an error, never invalid output.
"""

from __future__ import annotations

import json
import math
from typing import Any


def jsonable(o: Any) -> Any:
    """``o`` as plain JSON values: non-finite floats -> None, numpy -> Python, paths -> str, tuples
    and sets -> lists (sets sorted when they can be), dict keys -> str. Other objects pass unchanged
    (the encoder then refuses them with TypeError)."""
    if o is None or isinstance(o, (bool, str, int)):
        return o
    if isinstance(o, float):
        return o if math.isfinite(o) else None
    if isinstance(o, dict):
        return {(k if isinstance(k, str) else str(k)): jsonable(v) for k, v in o.items()}
    if isinstance(o, (list, tuple)):
        return [jsonable(v) for v in o]
    if isinstance(o, (set, frozenset)):
        try:
            return [jsonable(v) for v in sorted(o)]
        except TypeError:
            return [jsonable(v) for v in o]
    try:
        import numpy as np

        if isinstance(o, np.ndarray):
            return jsonable(o.tolist())
        if isinstance(o, np.generic):
            return jsonable(o.item())
    except ImportError:  # pragma: no cover - numpy is a dependency
        pass
    if hasattr(o, "__fspath__"):
        return str(o)
    return o


def dumps(o: Any, **kwargs: Any) -> str:
    """``json.dumps`` of ``jsonable(o)`` with ``allow_nan=False`` (``kwargs``: indent, sort_keys, …)."""
    return json.dumps(jsonable(o), allow_nan=False, **kwargs)
