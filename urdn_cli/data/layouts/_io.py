"""File writing shared by the layouts' writers: 8-bit PNG images, KITTI's uint16 depth PNG, hard
links, split files. No paths here: each layout module says where its files go."""

from __future__ import annotations

import os
import shutil
from pathlib import Path

import numpy as np

from ..split_files import split_path


def write_png(path: Path, rgb: np.ndarray) -> None:
    """RGB float ``(H, W, 3)`` in ``[0, 1]`` -> 8-bit PNG at zlib level 1. OSError when it cannot be written."""
    import cv2

    img = np.clip(np.rint(rgb[..., ::-1] * 255.0), 0, 255).astype(np.uint8)
    if not cv2.imwrite(str(path), img, [cv2.IMWRITE_PNG_COMPRESSION, 1]):
        raise OSError(f"cannot write {path}")


def write_depth_png(path: Path, depth: np.ndarray) -> None:
    """Depth float ``(H, W)`` metres -> KITTI's uint16 PNG: depth·256, 0 for none.

    Depths of 255 m and more, and non-positive ones, are none.
    """
    import cv2

    d = np.where((depth > 0) & (depth < 255.0), np.rint(depth * 256.0), 0).astype(np.uint16)
    if not cv2.imwrite(str(path), d):
        raise OSError(f"cannot write {path}")


def link_or_copy(src: Path, dst: Path) -> None:
    """Hard-link ``dst`` to ``src``: the same bytes, no extra space. Copy where links are not allowed."""
    try:
        os.link(src, dst)
    except OSError:
        shutil.copyfile(src, dst)


def write_splits(root: Path, lines: dict[str, list[str]], name: str = "eigen") -> None:
    """``splits/<name>/<kind>_files.txt`` for each kind of ``lines``, one line each, at ``split_files.split_path``."""
    for kind, ls in lines.items():
        path = split_path(root, name, kind)
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text("".join(x + "\n" for x in ls))
