"""Where a split line's files are: ``FramePaths`` and ``frame_paths`` for both layouts; ``inside``: every
dataset-relative path (a split line's folder, a layout's file) stays inside the dataset root."""

from __future__ import annotations

import os
from dataclasses import dataclass, fields
from pathlib import Path

from ..errors import UserError
from .split_files import SplitLine


def within(root_real: str, real: str) -> bool:
    """True when the resolved path ``real`` is the resolved folder ``root_real`` or below it (pure: both
    are ``os.path.realpath`` results, absolute and normalised)."""
    if real == root_real:
        return True
    base = root_real if root_real.endswith(os.sep) else root_real + os.sep
    return real.startswith(base)


def inside(root: str | os.PathLike, path: str | os.PathLike, what: str = "path") -> Path:
    """``path`` (as given) when its ``realpath`` is inside ``root``'s (``..`` and symlinks resolved);
    UserError naming ``path`` otherwise: a split line ``../../outside/…`` or a symlink out of the dataset
    is never read. ``what`` names the path in the message ("split line folder", ...)."""
    real = os.path.realpath(path)
    root_real = os.path.realpath(root)
    if not within(root_real, real):
        raise UserError(f"{what} leaves the dataset folder {root} (it resolves to {real}); urdn reads only "
                        "inside the dataset", path)
    return Path(path)


def check_inside(root: str | os.PathLike, fp: FramePaths) -> FramePaths:
    """``fp`` when every path it holds is ``inside`` ``root``; UserError naming the first that is not."""
    for f in fields(fp):
        v = getattr(fp, f.name)
        if isinstance(v, Path):
            inside(root, v, f.name.replace("_", " "))
    return fp


@dataclass(frozen=True)
class FramePaths:
    """Files of one frame. ``dense_depth``/``dense_distance``: synthetic float32 ``.npy`` metres (z-depth /
    distance along the ray); ``improved_gt``: KITTI uint16 PNG (depth·256); ``calib_dir``: the KITTI date
    folder (calib_cam_to_cam.txt, calib_velo_to_cam.txt) or the WoodScape calibration file;
    ``camera_id``: "02"/"03" (KITTI) or "FV", ... (WoodScape). Optional paths are None when absent."""

    image: Path
    velodyne: Path | None
    dense_depth: Path | None
    dense_distance: Path | None
    improved_gt: Path | None
    calib_dir: Path
    camera_id: str


def _opt(p: Path) -> Path | None:
    return p if p.exists() else None


def frame_paths(root: str | Path, line: SplitLine, raw: bool = True) -> FramePaths:
    """The files of ``line``: raw (distorted; KITTI ``_extract`` frame matched by timestamp) or rectified."""
    from .layouts import detect, get_layout

    root = Path(root)
    return check_inside(root, get_layout(detect(root)).frame_paths(root, line, raw=raw))


__all__ = ["FramePaths", "frame_paths", "_opt", "inside", "within", "check_inside"]
