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
``LAYOUTS``.
"""

from __future__ import annotations

from pathlib import Path
from types import ModuleType

from ...errors import UserError

#: layout name -> module name, in detection order
LAYOUTS = {"woodscape": "woodscape", "kitti": "kitti_raw"}


def get_layout(name: str) -> ModuleType:
    """The layout module ``name`` ("kitti" or "woodscape")."""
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
    raise UserError("not a KITTI raw (<date>/calib_cam_to_cam.txt) or WoodScape (rgb_images/) dataset", root)
