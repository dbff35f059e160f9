"""The WoodScape release layout: detection, frame paths, training samples (pairs, crops), eval grouping.

``rgb_images/<id>_<cam>.png`` with ``previous_images``, per-image ``calibration_data`` and
``vehicle_data`` (``urdn_cli.data.woodscape``); car-body crops in ``urdn_cli.data.crops``. Written by
``urdn synth --layout woodscape`` (consecutive ids) and ``--layout woodscape_release`` (the
release's shape).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ...errors import UserError
from .. import crops as C
from .. import woodscape as WS
from ..dataset import Sample, _missing, _raise_missing
from ..paths import FramePaths
from ..splits import SplitLine

NAME = "woodscape"
WRITER = "woodscape_release"


def detect(root: Path) -> bool:
    """``rgb_images/`` is there."""
    return (Path(root) / "rgb_images").is_dir()


def frame_paths(root: Path, line: SplitLine, raw: bool = True) -> FramePaths:
    """The files of one id (always the raw fisheye image)."""
    return WS.woodscape_paths(root, line)


def calibration_key(line: SplitLine, fp: FramePaths) -> str:
    """``<car>/<camera>``: Car1 below id 6054, each car's four cameras."""
    return f"{C.car_of(line.frame)}/{fp.camera_id}"


def samples(root: Path, lines: list[SplitLine], raw: bool, train: bool, min_speed: float, crops=None):
    """Samples of WoodScape ids: (previous, current) pairs, with frame t+1 where the next id continues
    this one (``urdn synth``'s consecutive ids). Without a ``vehicle_data/`` folder there is no
    odometry (NaN); with one, every image needs its vehicle data. Every image needs its calibration.
    ``raw``: unused (always raw). Returns (samples, cameras by key ``<cam>/<sha256>``, odometry)."""

    odometry = (root / "vehicle_data").is_dir()
    missing: list[tuple[str, str, str]] = []
    prelim = []
    for ln in lines:
        files = WS.frame_files(root, ln)
        need = {"calib": "calibration", "prev": "previous image", "cur": "image"}
        if odometry:
            need.update(v_prev="vehicle data", v_cur="vehicle data")
        bad = [(str(files[k]), what, str(ln)) for k, what in need.items() if _missing([files[k]])]
        missing += bad
        if not bad:
            prelim.append((ln, files))
    _raise_missing(missing)
    samples, cams = [], {}
    for ln, files in prelim:
        nxt = WS.next_frame(files, odometry)
        if odometry:
            disp, speed = WS.displacements(files, nxt)
            if train and speed < min_speed:
                continue
        else:
            disp = np.full(2, np.nan, dtype=np.float32)
        cam = WS.woodscape_camera(files["calib"])  # one JSON per image; equal lenses share a key below
        full = (cam.width, cam.height)
        try:
            box = C.box_for(crops, ln.frame, ln.side, full)
        except ValueError as e:
            raise UserError(str(e), files["calib"]) from None
        cam = C.crop_camera(cam, box)
        key = f"{ln.side}/{cam.geometry_sha256()}"
        cams.setdefault(key, cam)
        third = files["next"] if nxt else files["cur"]
        samples.append(Sample(ln, (files["prev"], files["cur"], third), disp, WS.mask_path(root, ln.side), key,
                              box, not nxt, full if box else None))
    return samples, cams, odometry
