"""The KITTI raw layout (Monodepth2's tree): detection, frame paths, training samples, eval grouping.

Split lines ``<date>/<drive>_sync <frame> <l|r>``; ``l``/``r`` are cameras 02/03, each calibrated by
its date's ``calib_cam_to_cam.txt`` (``urdn_cli.data.kitti``: drives, timestamps, OXTS, cameras).
Written by ``urdn synth --layout kitti`` (``data.synthetic.writer``).
"""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np

from ...errors import UserError
from .. import kitti as K
from ..dataset import Sample, _missing, _raise_missing, image_file
from ..paths import FramePaths
from ..splits import SplitLine

NAME = "kitti"
WRITER = "kitti"
_DATE = re.compile(r"^\d{4}_\d{2}_\d{2}$")


def detect(root: Path) -> bool:
    """A ``<date>/calib_cam_to_cam.txt`` is there."""
    return any(d.is_dir() and _DATE.match(d.name) and (d / "calib_cam_to_cam.txt").is_file()
               for d in Path(root).iterdir())


def frame_paths(root: Path, line: SplitLine, raw: bool = True) -> FramePaths:
    """The files of one line: the ``_extract`` exposure (raw) or the ``_sync`` frame (rectified)."""
    return K.kitti_paths(root, line, raw=raw)


def calibration_key(line: SplitLine, fp: FramePaths) -> str:
    """``<date>/image_<cam>``: each date and camera is its own calibration."""
    return f"{Path(fp.calib_dir).name}/image_{fp.camera_id}"


def samples(root: Path, lines: list[SplitLine], raw: bool, train: bool, min_speed: float, crops=None):
    """Samples of KITTI split lines; a drive without an ``oxts/`` folder has no odometry (NaN).
    Every line is checked before any is used: its date's calibration, timestamps, images (PNG, or
    the JPEG copy) and OXTS records. ``crops``: unused (KITTI has no car body in view).
    Returns (samples, cameras by calibration key ``<date>/<cam>/<raw|rect>``, all have odometry)."""
    missing: list[tuple[str, str, str]] = []
    samples, cams = [], {}
    prelim = []

    def miss(paths, what, ln) -> bool:
        bad = _missing(paths)
        missing.extend((b, what, str(ln)) for b in bad)
        return bool(bad)

    for ln in lines:
        cam = K.camera_id(ln.side)
        date_dir, sync, extract = K.drive_dirs(root, ln.folder)
        if miss([date_dir / "calib_cam_to_cam.txt"], f"calibration of date {date_dir.name}", ln):
            continue
        odometry = (sync / "oxts").is_dir()
        need = [sync / f"image_{cam}" / "timestamps.txt"]
        if odometry:
            need.append(sync / "oxts" / "timestamps.txt")
        if raw:
            need.append(extract / f"image_{cam}" / "timestamps.txt")
        if miss(need, "timestamps", ln):
            continue
        frames = [ln.frame - 1, ln.frame, ln.frame + 1]
        oxts = [sync / "oxts" / "data" / f"{f:010d}.txt" for f in frames] if odometry else []
        if raw:
            imgs = []
            for f in frames:
                try:
                    j = K.extract_frame(root, ln.folder, cam, f)
                    imgs.append(image_file(extract / f"image_{cam}" / "data" / f"{j:010d}.png"))
                except UserError:
                    imgs.append(extract / f"image_{cam}" / "data" / f"(timestamp of sync frame {f:010d})")
        else:
            imgs = [image_file(sync / f"image_{cam}" / "data" / f"{f:010d}.png") for f in frames]
        bad = miss(imgs, "image", ln)
        bad = miss(oxts, "OXTS record", ln) or bad
        if not bad:
            prelim.append((ln, tuple(imgs), date_dir, cam, sync, odometry))
    _raise_missing(missing)
    all_odometry = True
    for ln, imgs, date_dir, cam, sync, odometry in prelim:
        if odometry:
            disp, speed = K.displacements(sync, ln.frame)
            if train and speed < min_speed:
                continue
        else:
            disp, all_odometry = np.full(2, np.nan, dtype=np.float32), False
        key = f"{date_dir.name}/{cam}/{'raw' if raw else 'rect'}"
        if key not in cams:
            cams[key] = K.kitti_camera(date_dir, cam, raw=raw)
        samples.append(Sample(ln, imgs, disp, None, key))
    return samples, cams, all_odometry
