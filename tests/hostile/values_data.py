"""Tiny synthetic datasets for the hostile-values and hostile-messages cases (issue 25, part C2): rendered
once per session (about 5 s each), copied into each test's ``tmp_path`` before it is made hostile."""

from __future__ import annotations

import shutil
from pathlib import Path

_MADE: dict[str, Path] = {}


def _render(factory, camera: str, size: tuple[int, int]) -> Path:
    if camera not in _MADE:
        from urdn_cli.data.synthetic.writer import SynthOptions, synthesize

        out = factory.mktemp("hostile_values") / camera
        synthesize(SynthOptions(out=out, camera=camera, size=size, sequences=3, frames=3, seed=4,
                                lidar_azimuth_step=2.0))
        _MADE[camera] = out
    return _MADE[camera]


def kitti_copy(factory, dst: Path) -> Path:
    """A KITTI-raw dataset (96×32 raw images, 3 drives of 3 frames, OXTS) copied to ``dst``."""
    shutil.copytree(_render(factory, "kitti", (96, 32)), dst)
    return dst


def woodscape_copy(factory, dst: Path) -> Path:
    """A WoodScape dataset (64×48 fisheye images, vehicle_data JSON) copied to ``dst``."""
    shutil.copytree(_render(factory, "woodscape_fv", (64, 48)), dst)
    return dst


TRAIN = ["--preset", "tiny", "--set", "data.size=64x32", "--set", "optim.max_steps=2", "--set", "optim.batch_size=1"]
"""``urdn train`` options of a two-step run on these datasets (the refusals come before any step)."""
