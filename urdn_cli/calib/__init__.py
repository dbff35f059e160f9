"""Calibration files: read and write every supported format; convert between models.

Public API (stable; other modules rely on it)::

    read_camera(path, camera=None, fmt=None, rectified=False) -> Camera   # UserError on bad input
    write_camera(camera, path, fmt=None) -> Path                          # atomic

Formats (``fmt`` names): ``native`` (urdn-camera/1 YAML), ``kitti`` (calib_cam_to_cam.txt),
``woodscape`` (JSON), ``opencv-yaml`` / ``opencv-xml`` (FileStorage; ``opencv`` = YAML), ``kalibr``
(camchain YAML), ``basalt`` (calibration JSON), ``colmap`` (cameras.txt). Each module converts its
format's conventions at its boundary; the registry is in ``formats.py``.
"""

from __future__ import annotations

from pathlib import Path

from ..cameras import Camera
from ..errors import UserError
from .formats import FORMATS, detect, format_for_path, get_format, read_text, writable_formats

__all__ = ["FORMATS", "read_camera", "write_camera", "detect", "writable_formats", "render_camera"]


def read_camera(path: str | Path, camera: str | None = None, fmt: str | None = None,
                rectified: bool = False) -> Camera:
    """Read one camera from a calibration file (format detected from content unless ``fmt``).

    ``camera`` picks one camera of a multi-camera file (KITTI ``00``..``03``, default ``02``; Kalibr
    ``cam0``; Basalt ``0``; COLMAP camera id); ``rectified`` reads KITTI's rectified pinhole camera.
    Raises ``UserError`` naming the file and the problem.
    """
    path = Path(path)
    text = read_text(path)
    spec = get_format(fmt) if fmt is not None else detect(text, path)
    if rectified and spec.name != "kitti":
        raise UserError("--rectified applies to KITTI calibrations only", path)
    return spec.read(path, text, camera, rectified)


def render_camera(camera: Camera, fmt: str) -> str:
    """The file text of ``camera`` in ``fmt``; UserError naming the formats that can hold it."""
    spec = get_format(fmt)
    why = spec.can_hold(camera) if spec.write is not None else f"urdn cannot write {spec.name} files"
    if why:
        can = ", ".join(writable_formats(camera))
        raise UserError(f"--format {spec.name} cannot hold this camera ({why}); formats that can: {can}")
    return spec.write(camera)


def write_camera(camera: Camera, path: str | Path, fmt: str | None = None) -> Path:
    """Write ``camera`` atomically in ``fmt`` (default: from the file name, else native YAML)."""
    from ..fsutil import write_text_atomic

    fmt = fmt or format_for_path(Path(path), camera)
    return write_text_atomic(path, render_camera(camera, fmt))
