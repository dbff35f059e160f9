"""Datasets: KITTI raw and WoodScape readers, split files, and the synthetic generator (``synthetic/``).

Public API (docs/design.md, Dataset layouts)::

    read_split(path, layout=None) -> list[SplitLine]; split_path(root, name, kind) -> Path
    detect_layout(root) -> "kitti" | "woodscape"
    open_dataset(root, split="eigen", kind="train", size=(W, H), raw=True, augment=False,
                 min_speed=0.5) -> MonoDataset
    frame_paths(root, line, raw=True) -> FramePaths
"""

from __future__ import annotations

from pathlib import Path

from .paths import FramePaths, frame_paths
from .splits import SplitLine, parse_line, read_split, split_path


def detect_layout(root: str | Path) -> str:
    """``"woodscape"`` when ``rgb_images/`` is there, ``"kitti"`` when a ``<date>/calib_cam_to_cam.txt`` is
    (``layouts.detect``: one module per layout)."""
    from .layouts import detect

    return detect(root)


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
