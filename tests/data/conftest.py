"""Small synthetic datasets shared by the data tests (rendered once per session)."""

from __future__ import annotations

import pytest

from urdn_cli.data.synthetic.writer import SynthOptions, synthesize

KITTI_SIZE = (348, 128)  # a quarter of KITTI's 1392×512 raw image
WOODSCAPE_SIZE = (320, 242)  # a quarter of WoodScape's 1280×966


@pytest.fixture(scope="session")
def kitti_root(tmp_path_factory):
    out = tmp_path_factory.mktemp("synth") / "kitti"
    synthesize(SynthOptions(out=out, camera="kitti", size=KITTI_SIZE, sequences=2, frames=4, seed=3,
                            lidar_azimuth_step=0.36, dynamic=True))
    return out


@pytest.fixture(scope="session")
def woodscape_root(tmp_path_factory):
    out = tmp_path_factory.mktemp("synth") / "woodscape"
    synthesize(SynthOptions(out=out, camera="woodscape_fv", size=WOODSCAPE_SIZE, sequences=2, frames=4, seed=5,
                            lidar_azimuth_step=0.36))
    return out
