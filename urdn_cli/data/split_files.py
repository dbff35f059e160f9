"""Split files without their syntax: the line value, where a split's file lives, and reading it.

A layout owns its line syntax (``data/layouts/<layout>.py``: ``parse_line``, ``format_line``). This module
knows no syntax. It holds what every layout shares: the ``SplitLine`` a line reads to, the path of a
split file, and the loop that hands a file's lines to a parser.
"""

from __future__ import annotations

import os
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

from ..errors import UserError
from ..inputs import read_text_or_fail


@dataclass(frozen=True)
class SplitLine:
    """One sample of a split.

    KITTI: ``folder`` is "<date>/<drive>_sync", or the sequence number for odometry. ``frame`` is the
    frame index. ``side`` is the side letter as written. WoodScape: ``folder`` is "", ``frame`` the
    numeric id and ``side`` the camera, e.g. "FV" or "MVL".

    ``written`` is the layout's ``format_line`` that read it. It takes no part in equality or hashing.
    ``str(line)`` is the line in that syntax. A line made without a layout falls back to Monodepth2's
    ``<folder> %010d <side>``, or to WoodScape's ``%05d_<side>`` where ``folder`` is empty.
    """

    folder: str
    frame: int
    side: str
    written: Callable[[SplitLine], str] | None = field(default=None, compare=False, repr=False)

    def __str__(self) -> str:
        if self.written is not None:
            return self.written(self)
        if self.folder:
            return f"{self.folder} {self.frame:010d} {self.side}"
        return f"{self.frame:05d}_{self.side}"


def read_lines(path: str | Path, parse: Callable[[str, str], SplitLine]) -> list[SplitLine]:
    """Every non-blank line of a split file, each through ``parse(text, where)``.

    ``where`` is ``"line N: "``. A ValueError from ``parse`` becomes a UserError naming the file. A
    byte-order mark, U+FEFF, is dropped from the start of a line. Windows editors write one first, and
    a concatenation of such files puts one at the start of a line.
    """
    path = Path(path)
    text = read_text_or_fail(path, "split file")
    out = []
    for n, line in enumerate(text.splitlines(), 1):
        line = line.lstrip("\ufeff")
        if not line.strip():
            continue
        try:
            out.append(parse(line, f"line {n}: "))
        except ValueError as e:
            raise UserError(str(e), path) from None
    return out


def split_path(root: str | Path, name: str, kind: str) -> Path:
    """``<root>/splits/<name>/<kind>_files.txt``, or ``<kind>.txt`` where only that exists.

    ``<kind>.txt`` is OmniDet's name: its ``data/train.txt``, ``val.txt`` and ``test.txt`` copied as they
    ship. UserError when ``name`` leads out of ``<root>/splits``.
    """
    folder = Path(root) / "splits"
    path = folder / name / f"{kind}_files.txt"
    if os.path.isabs(name) or ".." in Path(name).parts:
        raise UserError(f"split name {name!r} leads out of {folder}: give a name, or --split-file FILE", path)
    omnidet = path.with_name(f"{kind}.txt")
    return omnidet if not path.is_file() and omnidet.is_file() else path
