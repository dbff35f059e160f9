"""A toy dataset layout, registered only by ``test_layout_plugin``: one camera, LiDAR in its frame.

The tree it knows (and no other module does)::

    camera.yaml                 the one calibration (urdn's native YAML, no extrinsic: LiDAR = camera frame)
    pictures/<n>.png            frame n
    scans/<n>.bin               its LiDAR scan, float32 (N, 4) x, y, z, reflectance in the camera frame
    splits/<split>/test_files.txt   lines ``shot <n>``, its own syntax

It sets none of ``Layout``'s answers: every evaluation default is the registry's. Its split-line syntax
``shot <n>`` is its own. KITTI raw nearly reads it: two fields, a number second, Monodepth2's
``image <n>``, which KITTI raw refuses. A line read without a layout goes to the first that reads it.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from urdn_cli.data.layouts import Synthesis
from urdn_cli.data.paths import FramePaths
from urdn_cli.data.split_files import SplitLine

NAME = "toy"
WRITER = "toy"
CAMERA = "camera.yaml"
PICTURES = "pictures"
SCANS = "scans"


LINE_SYNTAX = "'shot <n>'"


def parse_line(text: str) -> SplitLine | None:
    """``shot <n>`` -> SplitLine(``toy``, n, ``cam``), or None when not in that syntax."""
    parts = text.split()
    if len(parts) == 2 and parts[0] == "shot" and parts[1].isdigit():
        return SplitLine(NAME, int(parts[1]), "cam")
    return None


def format_line(line: SplitLine) -> str:
    """``shot <n>``."""
    return f"shot {line.frame}"


def detect(root: Path) -> bool:
    """``scans/`` and ``camera.yaml`` are there."""
    return (Path(root) / SCANS).is_dir() and (Path(root) / CAMERA).is_file()


def frame_paths(root: Path, line, raw: bool = True) -> FramePaths:
    """The files of split line ``shot <n>`` (``raw`` unused: the one camera is raw)."""
    root = Path(root)
    return FramePaths(image=root / PICTURES / f"{line.frame}.png", velodyne=root / SCANS / f"{line.frame}.bin",
                      dense_depth=None, dense_distance=None, improved_gt=None, calib_dir=root / CAMERA,
                      camera_id="cam")


def calibration_file(fp: FramePaths) -> Path:
    """The one calibration file."""
    return Path(fp.calib_dir)


def calibration_key(line, fp: FramePaths) -> str:
    """``toy/cam``: one calibration."""
    return "toy/cam"


class Writer:
    """Writes the toy tree: its calibration, frames with scans, the test split."""

    def __init__(self, root: Path) -> None:
        self.root = Path(root)

    def calibration(self, camera) -> None:
        from urdn_cli.calib import write_camera

        write_camera(camera, self.root / CAMERA)

    def frame(self, n: int, rgb: np.ndarray, scan: np.ndarray) -> None:
        import cv2

        for folder in (PICTURES, SCANS):
            (self.root / folder).mkdir(parents=True, exist_ok=True)
        cv2.imwrite(str(self.root / PICTURES / f"{n}.png"), rgb[..., ::-1])
        np.asarray(scan, np.float32).tofile(self.root / SCANS / f"{n}.bin")

    def split(self, split: str, frames: list[int]) -> None:
        folder = self.root / "splits" / split
        folder.mkdir(parents=True, exist_ok=True)
        (folder / "test_files.txt").write_text("".join(format_line(SplitLine(NAME, n, "cam")) + "\n" for n in frames))


def points_at(camera, distance: float, step: int = 3) -> np.ndarray:
    """(N, 4) float32 points ``distance`` m along the rays of every ``step``-th pixel centre of ``camera``."""
    grid = camera.pixel_grid()[::step, ::step].reshape(-1, 2)
    rays, valid = camera.unproject(grid)
    xyz = rays[valid] * distance
    return np.concatenate([xyz, np.ones((len(xyz), 1))], 1).astype(np.float32)


def write_synthetic(opts, setup, root: Path, progress) -> dict:
    """``urdn synth --layout toy``: ``opts.frames`` grey frames of the set-up's camera, each scan on a
    10 m sphere around it, all in the test split (no rendering: the toy proves the dispatch)."""
    cam = setup.raw.camera
    w = Writer(root)
    w.calibration(cam)
    for n in range(opts.frames):
        w.frame(n, np.full((cam.height, cam.width, 3), 128, np.uint8), points_at(cam, 10.0))
    w.split("toy", list(range(opts.frames)))
    return {"sequences": 1, "frames": opts.frames}


SYNTHESIS = (Synthesis("toy", 10.0, "tests.data.toy_layout:write_synthetic"),)
