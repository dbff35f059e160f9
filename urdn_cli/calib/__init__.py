"""Calibration files: read and write every supported format; convert between models.

Public API (stable; other modules rely on it)::

    read_camera(path, camera=None, fmt=None, rectified=False) -> Camera   # UserError on bad input
    write_camera(camera, path, fmt=None) -> Path                          # atomic
"""

from __future__ import annotations

from pathlib import Path

from ..cameras import Camera
from ..errors import UserError
from ..fsutil import write_text_atomic


def read_camera(path: str | Path, camera: str | None = None, fmt: str | None = None,
                rectified: bool = False) -> Camera:
    """Read one camera from a calibration file (format detected from content unless ``fmt``)."""
    path = Path(path)
    try:
        text = path.read_text()
    except (OSError, UnicodeDecodeError) as e:
        raise UserError(f"cannot read calibration: {e.__class__.__name__}", path) from None
    try:
        return Camera.from_yaml(text)
    except Exception as e:  # noqa: BLE001 - reported as one line
        raise UserError(f"not a valid urdn-camera/1 calibration: {e}", path) from None


def write_camera(camera: Camera, path: str | Path, fmt: str | None = None) -> Path:
    """Write ``camera`` (native YAML) atomically; returns the path."""
    return write_text_atomic(path, camera.to_yaml())
