"""The readers on the real reference files (only where ../shared/reference exists), against the
fixtures' numbers: the fixtures must be the real files' layouts and values."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from urdn_cli.calib import read_camera
from urdn_cli.calib.kitti import read_kitti_calib, velo_to_cam

from . import fixtures as F

REF = Path(__file__).resolve().parents[2] / ".." / "shared" / "reference"
pytestmark = pytest.mark.skipif(not REF.is_dir(), reason="../shared/reference is absent")


def test_kitti(tmp_path):
    real = read_kitti_calib(REF / "kitti/2011_09_26/calib_cam_to_cam.txt")
    fix = read_kitti_calib(F.write(tmp_path, "c.txt", F.KITTI_CAM_TO_CAM))
    for k in fix:
        np.testing.assert_array_equal(real[k], fix[k], err_msg=k)
    assert read_camera(REF / "kitti/2011_09_26/calib_cam_to_cam.txt").params == F.KITTI_02
    np.testing.assert_array_equal(velo_to_cam(REF / "kitti/2011_09_26/calib_velo_to_cam.txt"),
                                  velo_to_cam(F.write(tmp_path, "v.txt", F.KITTI_VELO_TO_CAM)))


@pytest.mark.parametrize("rel,text", [("woodscape/00000_FV.json", F.WOODSCAPE_FV),
                                      ("basalt/euroc_ds_calib.json", F.BASALT_DS),
                                      ("kalibr/camchain-ds.yaml", F.KALIBR_CAMCHAIN)])
def test_single_camera_files(rel, text, tmp_path):
    real = read_camera(REF / rel)
    fix = read_camera(F.write(tmp_path, Path(rel).name, text))
    assert real.model == fix.model and real.params == fix.params and real.extrinsics == fix.extrinsics
