"""Where tables live by default, and load-or-bake for callers (training) that just need one."""

from __future__ import annotations

import re
from collections.abc import Sequence
from dataclasses import replace
from pathlib import Path

from ..cameras import Camera
from ..errors import UserError
from .bake import bake
from .store import load
from .table import Lut, LutMismatch


def safe_name(name: str) -> str:
    """``name`` with every character outside [A-Za-z0-9._-] replaced by ``_`` (never empty)."""
    s = re.sub(r"[^A-Za-z0-9._-]+", "_", str(name)).strip("._")
    return s or "camera"


def default_path(camera: Camera, size: Sequence[int], folder: str | Path = "luts") -> Path:
    """``<folder>/<camera.name>_<W>x<H>.h5`` (folder ``luts`` by default, relative to the caller)."""
    return Path(folder) / f"{safe_name(camera.name)}_{int(size[0])}x{int(size[1])}.h5"


def get_or_bake(camera: Camera, size: Sequence[int], scales: int = 4,
                folder: str | Path = "luts") -> Lut:
    """The table of ``camera`` at ``size`` from ``default_path`` when that file is a readable table
    of this geometry with at least ``scales`` scales; otherwise bake it (no crop) and save it there.

    ``camera`` may be the calibration at its own size or the training camera at ``size`` (then a
    table baked with a crop is accepted too: its training camera is compared as it is).
    """
    size = (int(size[0]), int(size[1]))
    path = default_path(camera, size, folder)
    if path.is_file():
        try:
            lut = load(path, expect=camera, size=size)
            if lut.num_scales >= scales:
                return lut
        except (LutMismatch, UserError):
            pass
    lut = bake(camera, size, scales)
    lut.save(path)
    return replace(lut, path=path)
