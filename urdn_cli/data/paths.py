"""Where a split line's files are: ``FramePaths`` and ``frame_paths`` for both layouts."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from .splits import SplitLine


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
    return get_layout(detect(root)).frame_paths(root, line, raw=raw)


__all__ = ["FramePaths", "frame_paths", "_opt"]
