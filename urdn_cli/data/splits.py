"""Split files: Monodepth2's ``<date>/<drive>_sync <frame> <side>`` lines and WoodScape's ``00012_FV`` ids.

Monodepth2's splits as they ship: ``eigen`` (test), ``eigen_zhou``, ``eigen_full``, ``benchmark``
(train/val) and ``eigen_benchmark`` (test) name KITTI raw sync frames; ``odom`` names KITTI odometry
frames with the same syntax (``<sequence> <frame> <side>``, e.g. ``9 0 l``). The side is ``l``/``r``
or, as Monodepth2's ``side_map`` also accepts, ``2``/``3`` (cameras 02/03). ``benchmark/test_files.txt``
holds ``image <n>`` lines (KITTI's depth-prediction test images, whose ground truth is not public):
they are refused with that reason.
"""

from __future__ import annotations

import os
import re
from dataclasses import dataclass
from pathlib import Path

from ..errors import UserError
from ..inputs import read_text_or_fail

_WOODSCAPE = re.compile(r"^(\d+)_([A-Za-z]{2,3})(?:\.png)?$")
SIDES = ("l", "r", "2", "3")
"""Side letters of a KITTI line: ``l``/``2`` is camera 02 (left colour), ``r``/``3`` camera 03."""


@dataclass(frozen=True)
class SplitLine:
    """One sample. KITTI: ``folder`` "<date>/<drive>_sync" (odometry: the sequence number), ``frame``
    index, ``side`` one of ``SIDES`` as written.
    WoodScape: ``folder`` "", ``frame`` the numeric id, ``side`` the camera ("FV", "MVL", ...)."""

    folder: str
    frame: int
    side: str

    def __str__(self) -> str:
        if self.folder:
            return f"{self.folder} {self.frame:010d} {self.side}"
        return f"{self.frame:05d}_{self.side}"


def parse_line(text: str, where: str = "") -> SplitLine:
    """One split line -> SplitLine (ValueError naming the problem)."""
    parts = text.split()
    if len(parts) == 3:
        folder, frame, side = parts
        if side not in SIDES:
            raise ValueError(f"{where}side must be 'l', 'r', '2' or '3', got {side!r}")
        if not frame.isdigit():
            raise ValueError(f"{where}frame must be an integer, got {frame!r}")
        return SplitLine(folder.strip("/"), int(frame), side)
    if len(parts) == 1:
        m = _WOODSCAPE.match(parts[0])
        if m:
            return SplitLine("", int(m.group(1)), m.group(2))
    if len(parts) == 2 and parts[1].isdigit():
        raise ValueError(f"{where}{text.strip()[:60]!r} names an image of KITTI's depth-prediction test set "
                         "(Monodepth2's benchmark/test_files.txt): it has no public ground truth and no "
                         "neighbour frames, so it can be neither trained nor evaluated on; predict it with "
                         "urdn predict")
    raise ValueError(f"{where}expected '<date>/<drive>_sync <frame> <l|r|2|3>' or '<id>_<camera>', "
                     f"got {text[:60]!r}")


def read_split(path: str | Path) -> list[SplitLine]:
    """Every non-blank line of a split file. UserError naming the file (and line) when it is bad. A
    byte-order mark (U+FEFF, which Windows editors put first, and a concatenation of such files at the start
    of a line) is not part of the line: it is dropped, not read as the start of a folder name."""
    path = Path(path)
    text = read_text_or_fail(path, "split file")
    out = []
    for n, line in enumerate(text.splitlines(), 1):
        line = line.lstrip("\ufeff")
        if not line.strip():
            continue
        try:
            out.append(parse_line(line, f"line {n}: "))
        except ValueError as e:
            raise UserError(str(e), path) from None
    return out


def split_path(root: str | Path, name: str, kind: str) -> Path:
    """``<root>/splits/<name>/<kind>_files.txt`` or, where only that exists, ``<kind>.txt`` (OmniDet's
    ``data/train.txt``, ``val.txt``, ``test.txt`` copied as they ship); UserError when ``name`` leads out
    of ``<root>/splits``."""
    folder = Path(root) / "splits"
    path = folder / name / f"{kind}_files.txt"
    if os.path.isabs(name) or ".." in Path(name).parts:
        raise UserError(f"split name {name!r} leads out of {folder}: give a name, or --split-file FILE", path)
    omnidet = path.with_name(f"{kind}.txt")
    return omnidet if not path.is_file() and omnidet.is_file() else path


def overlap_warning(test_path: str | Path, lines: list[SplitLine]) -> str | None:
    """A one-line warning when lines of the test split ``test_path`` are also in the training split beside
    it (``train_files.txt`` or ``train.txt``: OmniDet's ``test.txt`` reuses 406 names of its ``train.txt``);
    None when none is, or there is no training split there."""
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
