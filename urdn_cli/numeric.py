"""Numbers from users' files and flags: finite and in range, or one line naming the option or key.

- ``in_range(value, what, lo, hi)``: a float that is finite and inside its bounds (UserError naming
  ``what`` otherwise: NaN, infinity, ``1e308`` minutes are refused before any work starts).
- ``int_limit(e)``: Python refuses to read an integer of more than 4300 digits
  (``sys.get_int_max_str_digits``) with a ValueError that tells the user to raise the limit; the
  readers of TOML, YAML and JSON turn it into ``"holds an integer of more than 4300 digits"``.
"""

from __future__ import annotations

import math
import re

from .errors import UserError

_INT_LIMIT = re.compile(r"Exceeds the limit \((\d+) digits\) for integer string conversion")


def int_limit(e: BaseException) -> str | None:
    """The one-line cause when ``e`` is Python's integer-digit limit (reading or printing an integer of
    more than ``sys.get_int_max_str_digits()`` digits); None for any other error."""
    m = _INT_LIMIT.search(str(e))
    return f"holds an integer of more than {m.group(1)} digits" if m else None


def in_range(value: object, what: str, lo: float | None = None, hi: float | None = None, *,
             lo_open: bool = True, unit: str = "") -> float:
    """``value`` as a float when it is a finite number in ``(lo, hi]`` (``[lo, hi]`` with
    ``lo_open=False``; a bound of None is no bound). UserError naming ``what`` (an option or key)
    otherwise, with the range and ``unit`` (e.g. ``" minutes"``) in the message."""
    if isinstance(value, bool):
        raise UserError(f"{what} must be a number, got {value!r}")
    try:
        v = float(value)  # type: ignore[arg-type]
    except (TypeError, ValueError, OverflowError):
        raise UserError(f"{what} must be a number, got {value!r}") from None
    if not math.isfinite(v):
        raise UserError(f"{what} must be a finite number, got {value!r}")
    low_ok = lo is None or (v > lo if lo_open else v >= lo)
    high_ok = hi is None or v <= hi
    if not (low_ok and high_ok):
        left = "" if lo is None else ("(" if lo_open else "[") + f"{lo:g}"
        span = f"in {left or '(-inf'}, {'inf)' if hi is None else f'{hi:g}]'}"
        raise UserError(f"{what} must be {span}{unit}, got {v:g}")
    return v
