"""Split files as callers name them: each line is read by a layout's own syntax.

The syntaxes live with their layouts (``data/layouts/<layout>.py``: ``parse_line``, ``format_line``).
KITTI raw and KITTI odometry write Monodepth2's ``<folder> <frame> <side>``, e.g. ``9 0 l``. WoodScape
writes ids, ``00012_FV``. A new layout brings its own. ``parse_line`` and ``read_split`` read a line by
the layout named, or by the first layout that reads it. ``benchmark/test_files.txt`` holds
``image <n>`` lines, KITTI's depth-prediction test images. They are refused: their ground truth is not
public.

Monodepth2's splits as they ship: ``eigen`` is a test split. ``eigen_zhou``, ``eigen_full`` and
``benchmark`` hold train and val. ``eigen_benchmark`` is a test split. All name KITTI raw sync frames.
``odom`` names KITTI odometry frames.
"""

from __future__ import annotations

from pathlib import Path

from ..errors import UserError
from .layouts import parse_line, read_split
from .layouts._lines import SIDES
from .split_files import SplitLine, split_path

__all__ = ["SIDES", "SplitLine", "overlap_warning", "parse_line", "read_split", "split_path"]


def overlap_warning(test_path: str | Path, lines: list[SplitLine]) -> str | None:
    """A one-line warning when lines of the test split ``test_path`` are also in its training split.

    The training split is ``train_files.txt`` or ``train.txt`` beside it. OmniDet's ``test.txt`` reuses
    406 names of its ``train.txt``. None when no line is shared, or there is no training split there.
    """
    folder = Path(test_path).parent
    train = next((p for p in (folder / "train_files.txt", folder / "train.txt") if p.is_file()), None)
    if train is None or Path(test_path).name.startswith("train"):
        return None
    try:
        seen = set(read_split(train))
    except UserError:
        return None
    shared = sum(ln in seen for ln in set(lines))
    if not shared:
        return None
    return (f"{shared} of the {len(set(lines))} test lines of {test_path} are also in {train}: "
            "scores on them are not held out")
