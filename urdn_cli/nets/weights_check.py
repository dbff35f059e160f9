"""Why torch refused a weights file, in one line, and whether a state dict holds only finite numbers.

Both a checkpoint (``checkpoint.py``) and pretrained weights (``encoder.read_state_dict``) are read with
``torch.load(weights_only=True)``; their messages come from here. Torch's advice to load a file unsafely
is never passed on.
"""

from __future__ import annotations

import re
from collections.abc import Mapping

import torch


def python_object(e: BaseException) -> str | None:
    """The name of the Python object (``posix.system``, ``argparse.Namespace``) that torch's weights-only
    reader refused in ``e``, in either of torch 2.x's wordings; None when ``e`` is no such refusal."""
    text = str(e)
    m = (re.search(r"Unsupported global: GLOBAL ([\w.]+)", text)
         or re.search(r"unsupported GLOBAL ([\w.]+) whose module [\w.]+ is blocked", text))
    return m.group(1) if m else None


def load_problem(e: BaseException) -> str:
    """One line for a failed ``torch.load(weights_only=True)``: the refused Python object (never torch's
    advice to load the file unsafely), the pickle operand, or the error's first sentence."""
    obj = python_object(e)
    if obj is not None:
        return f"refused: it holds a Python object ({obj}), not weights"
    return error_line(e)


def error_line(e: BaseException) -> str:
    """The error's first sentence (at most 200 characters), its refused Python object or its pickle operand;
    torch's advice to load the file unsafely is left out."""
    text = str(e)
    obj = python_object(e)
    if obj is not None:
        return f"it holds a Python object ({obj}), not weights"
    m = re.search(r"Unsupported operand (\d+)", text)
    if m:
        return f"unsupported pickle operand {m.group(1)}"
    lines = [ln.strip() for ln in text.splitlines() if ln.strip()]
    if lines and lines[0].startswith("Weights only load failed"):  # torch's advice to load unsafely: not passed on
        lines = [ln for ln in lines[1:] if "weights_only" not in ln and not ln.startswith("Check the documentation")]
    line = lines[0] if lines else ""
    line = line.split(". ")[0].rstrip(".")  # the first sentence: torch's hints run on for lines
    return line[:200] or type(e).__name__


def non_finite(state: Mapping[str, torch.Tensor]) -> str | None:
    """The first name in a state dict whose floating-point tensor holds NaN or infinity (None: all finite)."""
    for k, v in state.items():
        if v.is_floating_point() and v.numel() and not bool(torch.isfinite(v).all()):
            return k
    return None
