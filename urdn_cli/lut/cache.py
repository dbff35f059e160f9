"""Where tables live by default, and load-or-bake for callers that just need one, such as training.

A ``luts`` folder holds two kinds of table file:

- the user's: ``<folder>/<camera name>_<W>x<H>.h5``, written by ``urdn lut bake``. Training uses it
  when it fits: same geometry and size, enough scales, finite unit rays at every pixel. Otherwise
  training stops with one line naming it and the command that rebakes it. Training never overwrites it.
- training's own: ``<folder>/auto/<model>-<W>x<H>-s<scales>-<sha12>.h5``. It is keyed by the content
  of the training camera, ``Camera.geometry_sha256``. So it cannot collide with a user's table or
  with another calibration's. It is baked under the table's lock: a second training waits for the first.
"""

from __future__ import annotations

import re
from collections.abc import Sequence
from dataclasses import replace
from pathlib import Path

import numpy as np

from ..cameras import Camera
from ..errors import UserError
from ..limits import bake_memory, check_memory, check_table_size
from ..locking import exclusive
from .bake import bake, divisibility_problem
from .store import load, save
from .table import Lut, LutMismatch

BAKE_WAIT_S = 1800.0  # how long a training waits for another one baking the same table


def safe_name(name: str) -> str:
    """``name`` with every character outside ``[A-Za-z0-9._-]`` replaced by ``_``. Never empty."""
    s = re.sub(r"[^A-Za-z0-9._-]+", "_", str(name)).strip("._")
    return s or "camera"


def default_path(camera: Camera, size: Sequence[int], folder: str | Path = "luts") -> Path:
    """``<folder>/<camera.name>_<W>x<H>.h5``. The folder is ``luts`` by default, relative to the caller."""
    return Path(folder) / f"{safe_name(camera.name)}_{int(size[0])}x{int(size[1])}.h5"


def _training(camera: Camera, size: tuple[int, int]) -> Camera:
    return camera if (camera.width, camera.height) == size else camera.scaled(*size)


def auto_path(camera: Camera, size: Sequence[int], scales: int, folder: str | Path = "luts") -> Path:
    """``<folder>/auto/<model>-<W>x<H>-s<scales>-<sha256[:12]>.h5`` of the training camera's geometry."""
    size = (int(size[0]), int(size[1]))
    sha = _training(camera, size).geometry_sha256()[:12]
    return Path(folder) / "auto" / f"{safe_name(camera.model)}-{size[0]}x{size[1]}-s{int(scales)}-{sha}.h5"


def table_problem(lut: Lut, scales: int) -> str | None:
    """Why a readable table of the right geometry cannot be trained with; None when it can.

    The table may have too few scales, or no valid pixel. Or a ray at ANY pixel may not be finite, or
    not of unit norm. Invalid pixels hold the optical axis, and the warp samples them too.
    """
    if lut.num_scales < scales:
        return f"it has {lut.num_scales} scale(s), training needs {scales}"
    for s in range(scales):
        rays, valid = lut.rays(s), lut.valid(s)
        if not valid.any():
            return f"scale {s} has no valid pixel"
        finite = np.isfinite(rays).all(axis=-1)
        if not finite.all():  # at any pixel: the warp samples invalid pixels too (NaN crashes grid_sample)
            return (f"scale {s} has {int((~finite & valid).sum())} valid pixel(s) whose ray is not finite and "
                    f"{int((~finite & ~valid).sum())} marked invalid (the warp samples those too)")
        norm = np.linalg.norm(rays.astype(np.float64), axis=-1)
        if np.abs(norm - 1).max() > 1e-3:
            return f"scale {s} holds rays that are not unit vectors (|r| up to {norm.max():.4g})"
    return None


def _rebake_hint(camera: Camera, size: tuple[int, int], scales: int, path: Path) -> str:
    src = (camera.source or {}).get("file") if isinstance(camera.source, dict) else None
    calib = f"--calib {src}" if src else "--calib CALIB"
    cam_id = (camera.source or {}).get("camera") if isinstance(camera.source, dict) else None
    cam = f" --camera {cam_id}" if cam_id else ""
    return (f"rebake it with `urdn lut bake {calib}{cam} --size {size[0]}x{size[1]} --scales {scales} "
            f"--out {path} --force`, or move it away")


def _user_table(camera: Camera, size: tuple[int, int], scales: int, path: Path) -> Lut:
    try:
        lut = load(path, expect=camera, size=size)
    except UserError as e:  # not a table it may read (hostile, damaged, modified): say so, not "another camera"
        msg = str(e).replace(f"{path}: ", "")
        raise UserError(f"this table cannot be used ({msg}); {_rebake_hint(camera, size, scales, path)}",
                        path) from None
    except LutMismatch as e:
        msg = str(e)
        for p in (f"{path}: ",):
            msg = msg.replace(p, "")
        raise UserError(f"this table does not fit the training camera ({msg}); training never overwrites "
                        f"your table: {_rebake_hint(camera, size, scales, path)}", path) from None
    problem = table_problem(lut, scales)
    if problem is not None:
        raise UserError(f"this table cannot be trained with: {problem}; "
                        f"{_rebake_hint(camera, size, scales, path)}", path)
    return lut


def _usable(path: Path, camera: Camera, size: tuple[int, int], scales: int) -> Lut | None:
    if not path.is_file():
        return None
    try:
        lut = load(path, expect=camera, size=size)
    except (LutMismatch, UserError):
        return None
    return lut if table_problem(lut, scales) is None else None


def get_or_bake(camera: Camera, size: Sequence[int], scales: int = 4,
                folder: str | Path = "luts", table: str | Path | None = None) -> Lut:
    """The table of ``camera`` at ``size`` ``(W, H)`` with at least ``scales`` scales.

    ``table`` is a file the user named, ``data.lut``. When given, it is that one or a UserError: missing,
    or it does not fit. Else it is the user's table ``default_path`` when that exists. If it does not
    fit, the UserError names the rebake command. Else it is training's own content-keyed ``auto_path``
    table. That is baked without a crop, under its lock, when missing or unusable. ``camera`` may be the
    calibration at its own size. It may also be the training camera at ``size``. Then a user's table
    baked with a crop is accepted too.
    """
    size = check_table_size(size, "training size")
    problem = divisibility_problem(size, scales)
    if problem is not None:
        raise UserError(f"cannot bake the ray table: {problem}")
    if table is not None:
        if not Path(table).exists():
            raise UserError("data.lut: no such table (bake it with `urdn lut bake --out` first)", table)
        return _user_table(camera, size, scales, Path(table))
    user = default_path(camera, size, folder)
    if user.exists():
        return _user_table(camera, size, scales, user)
    path = auto_path(camera, size, scales, folder)
    found = _usable(path, camera, size, scales)
    if found is not None:
        return found
    with exclusive(path, "ray table", wait=BAKE_WAIT_S):
        found = _usable(path, camera, size, scales)  # baked by another run while we waited
        if found is not None:
            return found
        check_memory(bake_memory(size), f"baking the {size[0]}x{size[1]} ray table")
        lut = bake(camera, size, scales)
        problem = table_problem(lut, scales)
        if problem is not None:
            raise UserError(f"the calibration gives an unusable ray table at {size[0]}x{size[1]}: {problem}",
                            (camera.source or {}).get("file") if isinstance(camera.source, dict) else None)
        save(lut, path)
    return replace(lut, path=path)
