"""Monodepth2's split-line syntax, ``<folder> <frame> <side>``, shared by three layouts.

KITTI raw, KITTI odometry and frames read and write it. Each layout's ``parse_line`` and
``format_line`` call these. The side is ``l``/``r`` or ``2``/``3``, as Monodepth2's ``side_map`` also
accepts: cameras 02 and 03.
"""

from __future__ import annotations

from ..split_files import SplitLine

SIDES = ("l", "r", "2", "3")
"""Side letters of a line: ``l`` or ``2`` is camera 02, the left colour one; ``r`` or ``3`` is camera 03."""


def parse(text: str) -> SplitLine | None:
    """``<folder> <frame> <side>`` -> SplitLine, or None when the text has not three fields.

    ValueError when it has three but the side or the frame is wrong. Slashes around the folder are dropped.
    """
    parts = text.split()
    if len(parts) != 3:
        return None
    folder, frame, side = parts
    if side not in SIDES:
        raise ValueError(f"side must be 'l', 'r', '2' or '3', got {side!r}")
    if not frame.isdigit():
        raise ValueError(f"frame must be an integer, got {frame!r}")
    return SplitLine(folder.strip("/"), int(frame), side)


def text(line: SplitLine) -> str:
    """``<folder> %010d <side>``: how urdn names the frame in reports, caches and prediction files."""
    return f"{line.folder} {line.frame:010d} {line.side}"
