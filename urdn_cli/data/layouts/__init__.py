"""One module per dataset layout, each owning where that dataset keeps its files, and how they are
read and written (no module outside this package names a dataset's folders or files).

A layout module has ``NAME``, ``WRITER`` (the ``urdn synth --layout`` that writes it),
``detect(root) -> bool``, ``frame_paths(root, line, raw) -> FramePaths`` (image, LiDAR, ground truth,
calibration of a split line), ``calibration_file(fp) -> Path`` (what ``calib.read_camera`` reads for
it), ``samples(root, lines, raw, train, min_speed, crops)`` (the training samples of a split, every
file checked up front; -> (samples, cameras by calibration key, has odometry[, skipped: (line, why)])),
``calibration_key(line, fp) -> str`` (how ``urdn eval`` groups lines) and ``Writer(root)`` (its
calibrations, images, odometry, ground truth and split files; ``urdn synth`` writes through it).
``_io`` holds the writers' path-free helpers. A new dataset is one new module here, added to
``LAYOUTS``. A layout may also have ``default_lines(root, kind)``: the split of a folder that holds no
split files (the frames layout: your own recording); ``split_lines`` reads a split through it.
"""

from __future__ import annotations

from pathlib import Path
from types import ModuleType

from ...errors import UserError

#: layout name -> module name, in detection order
LAYOUTS = {"woodscape": "woodscape", "kitti": "kitti_raw", "odometry": "kitti_odometry", "frames": "frames"}


def get_layout(name: str) -> ModuleType:
    """The layout module ``name`` ("kitti", "woodscape", "odometry" or "frames")."""
    import importlib

    if name not in LAYOUTS:
        raise UserError(f"unknown dataset layout {name!r} (known: {', '.join(LAYOUTS)})")
    return importlib.import_module(f"{__name__}.{LAYOUTS[name]}")


def detect(root: str | Path) -> str:
    """The name of the first layout that recognises ``root``; UserError when none does."""
    root = Path(root)
    if not root.is_dir():
        raise UserError("dataset folder not found", root)
    for name in LAYOUTS:
        if get_layout(name).detect(root):
            return name
    raise UserError("not a KITTI raw (<date>/calib_cam_to_cam.txt), WoodScape (rgb_images/), KITTI odometry "
                    "(sequences/NN/calib.txt) or frames (images/, or a video, with one calibration file) dataset", root)


def split_lines(root: str | Path, split: str, kind: str, layout: str | None = None) -> tuple[Path, list]:
    """(split file path, its SplitLines) of ``<root>/splits/<split>/<kind>_files.txt``; where that file
    does not exist and the layout has ``default_lines``, that layout's default split (the path is
    then the absent file's). UserError when neither gives any line."""
    from ..splits import read_split, split_path

    path = split_path(root, split, kind)
    if not path.is_file():
        try:
            lay = get_layout(layout or detect(root))
        except UserError:  # not a dataset at all: the missing split is the first thing to say
            lay = None
        if hasattr(lay, "default_lines"):
            lines = lay.default_lines(Path(root), kind)
            if not lines:
                raise UserError(f"the recording's default {kind} split is empty (write {path})", root)
            return path, lines
        raise split_not_found(root, split, kind, path)
    lines = read_split(path)
    if not lines:
        raise UserError("split file lists no frames", path)
    return path, lines


def split_not_found(root: str | Path, split: str, kind: str, path: Path) -> UserError:
    """The error for a split the dataset does not have: the closest name it has (``did you mean``) and
    every split folder holding a ``kind`` file."""
    from ...errors import did_you_mean
    from ..splits import split_path

    folder = Path(root) / "splits"
    have = sorted(d.name for d in folder.iterdir() if d.is_dir() and split_path(root, d.name, kind).is_file()) \
        if folder.is_dir() else []
    there = f"; this dataset's {kind} splits: {', '.join(have)}" if have else f"; the dataset has no {kind} split"
    return UserError(f"split file not found (split {split!r}){did_you_mean(split, have)}{there}", path)


def has_split(root: str | Path, split: str, kind: str, layout: str | None = None) -> bool:
    """The split file exists, or the layout makes a default one (``split_lines``)."""
    from ..splits import split_path

    if split_path(root, split, kind).is_file():
        return True
    lay = get_layout(layout or detect(root))
    return hasattr(lay, "default_lines") and bool(lay.default_lines(Path(root), kind))
