"""Calibration files: read and write every supported format, and convert between models.

Public API. It is stable: other modules rely on it::

    read_camera(path, camera=None, fmt=None, rectified=False) -> Camera   # UserError on bad input
    write_camera(camera, path, fmt=None) -> Path                          # atomic

Formats, by their ``fmt`` names:

- ``native``: urdn-camera/1 YAML;
- ``kitti``: calib_cam_to_cam.txt;
- ``woodscape``: JSON;
- ``opencv-yaml`` and ``opencv-xml``: FileStorage. ``opencv`` means YAML;
- ``kalibr``: camchain YAML, and OpenVINS' ``%YAML:1.0`` imucam chains;
- ``basalt``: calibration JSON;
- ``colmap``: cameras.txt;
- ``ros``: camera_info YAML;
- ``camodocal``: CamOdoCal and VINS camera YAML;
- ``orbslam``: ORB-SLAM3 settings, read only.

Each module converts its format's conventions at its boundary. ``formats.py`` holds the registry and
detection by content. ``document.py`` holds a file's text and its lazy parse, ``Doc``.
"""

from __future__ import annotations

from pathlib import Path

from ..cameras import Camera
from ..errors import UserError
from .document import Doc, read_text
from .formats import FORMATS, detect, detect_doc, format_for_path, get_format, writable_formats

__all__ = ["FORMATS", "read_camera", "write_camera", "detect", "writable_formats", "render_camera"]


def read_camera(path: str | Path, camera: str | None = None, fmt: str | None = None,
                rectified: bool = False, size: tuple[int, int] | None = None) -> Camera:
    """Read one camera from a calibration file. The format is detected from the content unless ``fmt`` names it.

    ``camera`` picks one camera of a multi-camera file. It is KITTI's ``00``..``03``, by default ``02``;
    Kalibr's ``cam0``; Basalt's ``0``; a COLMAP camera id; or ORB-SLAM3's ``1`` or ``2``. ``rectified``
    reads KITTI's rectified pinhole camera. ``size`` ``(W, H)`` is the image size for a file that holds
    none, such as older ORB-SLAM3 settings. A file that holds one must agree with it. Raises
    ``UserError`` naming the file, the format it was read as, and the problem.
    """
    path = Path(path)
    doc = Doc(read_text(path), path)
    spec = get_format(fmt) if fmt is not None else detect_doc(doc)
    if rectified and spec.name != "kitti":
        raise UserError("--rectified applies to KITTI calibrations only", path)
    try:
        cam = spec.read(path, doc.text, camera, rectified, **({"size": size} if spec.takes_size else {}))
    except UserError as e:
        prefix = f"{path}: "
        msg = str(e)[len(prefix):] if str(e).startswith(prefix) else str(e)
        how = "forced" if fmt is not None else "recognised"
        raise UserError(f"{msg} (read as {spec.description}, {how})", path) from None
    except RecursionError:
        raise UserError(f"nested too deeply (read as {spec.description})", path) from None
    if size is not None and not spec.takes_size and (cam.width, cam.height) != tuple(size):
        raise UserError(f"--size {size[0]}x{size[1]} differs from the file's {cam.width}x{cam.height}", path)
    return cam


def render_camera(camera: Camera, fmt: str) -> str:
    """The file text of ``camera`` in ``fmt``; UserError naming the formats that can hold it."""
    spec = get_format(fmt)
    why = spec.can_hold(camera) if spec.write is not None else f"urdn cannot write {spec.name} files"
    if why:
        can = ", ".join(writable_formats(camera))
        raise UserError(f"--format {spec.name} cannot hold this camera ({why}); formats that can: {can}")
    return spec.write(camera)


def write_camera(camera: Camera, path: str | Path, fmt: str | None = None) -> Path:
    """Write ``camera`` atomically in ``fmt``. By default the format comes from the file name, else native YAML."""
    from ..fsutil import write_text_atomic

    fmt = fmt or format_for_path(Path(path), camera)
    return write_text_atomic(path, render_camera(camera, fmt))
