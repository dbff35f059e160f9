"""Datasets: KITTI raw and WoodScape readers, split files, and the synthetic generator (``synthetic/``).

Public API (interface 3)::

    read_split(path) -> list[SplitLine]; split_path(root, name, kind) -> Path
    detect_layout(root) -> "kitti" | "woodscape"
    open_dataset(root, split="eigen", kind="train", size=(W, H), raw=True, augment=False,
                 min_speed=0.5) -> MonoDataset
    frame_paths(root, line, raw=True) -> FramePaths
"""

from __future__ import annotations

import re
from pathlib import Path

from ..errors import UserError
from .paths import FramePaths, frame_paths
from .splits import SplitLine, parse_line, read_split, split_path

_DATE = re.compile(r"^\d{4}_\d{2}_\d{2}$")


def detect_layout(root: str | Path) -> str:
    """``"woodscape"`` when ``rgb_images/`` is there, ``"kitti"`` when a ``<date>/calib_cam_to_cam.txt`` is."""
    root = Path(root)
    if not root.is_dir():
        raise UserError("dataset folder not found", root)
    if (root / "rgb_images").is_dir():
        return "woodscape"
    for d in root.iterdir():
        if d.is_dir() and _DATE.match(d.name) and (d / "calib_cam_to_cam.txt").is_file():
            return "kitti"
    raise UserError("not a KITTI raw (<date>/calib_cam_to_cam.txt) or WoodScape (rgb_images/) dataset", root)


def open_dataset(*args, **kwargs):
    """See ``urdn_cli.data.dataset.open_dataset`` (imported lazily: it needs torch)."""
    from .dataset import open_dataset as _open

    return _open(*args, **kwargs)


def __getattr__(name: str):
    if name == "MonoDataset":
        from .dataset import MonoDataset

        return MonoDataset
    raise AttributeError(name)


__all__ = ["FramePaths", "MonoDataset", "SplitLine", "detect_layout", "frame_paths", "open_dataset",
           "parse_line", "read_split", "split_path"]
