"""End to end from calibration files in their own formats (fixtures written here with the real
numbers): KITTI raw calib_cam_to_cam.txt camera 02 and a WoodScape FV JSON."""

from __future__ import annotations

import json

import numpy as np
from typer.testing import CliRunner

from urdn_cli import lut
from urdn_cli.cli.main import app

from .fixtures import kitti02, woodscape_fv

KITTI_CAM_TO_CAM = """calib_time: 09-Jan-2012 13:57:47
corner_dist: 9.950000e-02
S_02: 1.392000e+03 5.120000e+02
K_02: 9.597910e+02 0.000000e+00 6.960217e+02 0.000000e+00 9.569251e+02 2.241806e+02 0.000000e+00 0.000000e+00 1.000000e+00
D_02: -3.691481e-01 1.968681e-01 1.353473e-03 5.677587e-04 -6.770705e-02
R_02: 9.999758e-01 -5.267463e-03 -4.552439e-03 5.251945e-03 9.999804e-01 -3.413835e-03 4.570332e-03 3.389843e-03 9.999838e-01
T_02: 5.956621e-02 2.900141e-04 2.577209e-03
S_rect_02: 1.242000e+03 3.750000e+02
R_rect_02: 9.998817e-01 1.511453e-02 -2.841595e-03 -1.511724e-02 9.998853e-01 -9.338510e-04 2.827154e-03 9.766976e-04 9.999955e-01
P_rect_02: 7.215377e+02 0.000000e+00 6.095593e+02 4.485728e+01 0.000000e+00 7.215377e+02 1.728540e+02 2.163791e-01 0.000000e+00 0.000000e+00 1.000000e+00 2.745884e-03
"""  # noqa: E501

WOODSCAPE_FV_JSON = {
    "extrinsic": {"quaternion": [0.5941767906169857, -0.5878843193897473, 0.3873184109007999, -0.3890121040340926],
                  "translation": [3.7484, 0.0, 0.66017]},
    "intrinsic": {"aspect_ratio": 1.0, "cx_offset": 3.942, "cy_offset": -3.093, "height": 966.0,
                  "k1": 339.749, "k2": -31.988, "k3": 48.275, "k4": -7.201, "model": "radial_poly",
                  "poly_order": 4, "width": 1280.0},
    "name": "FV",
}


def test_kitti_calib_file_camera_02_valid_everywhere(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    (tmp_path / "calib_cam_to_cam.txt").write_text(KITTI_CAM_TO_CAM)
    r = CliRunner().invoke(app, ["lut", "bake", "--calib", "calib_cam_to_cam.txt", "--camera", "02",
                                 "--size", "1392x512", "--json"])
    assert r.exit_code == 0, r.stderr
    out = json.loads(r.stdout)
    table = lut.load(out["path"], expect=kitti02(), size=(1392, 512))
    assert table.calibration.model == "brown_conrady"
    for s in range(4):
        assert table.valid(s).all()
        assert out["scales"][s]["valid_fraction"] == 1.0
        assert out["scales"][s]["roundtrip_max_px"] < 1e-4
    assert CliRunner().invoke(app, ["lut", "check", out["path"], "--calib", "calib_cam_to_cam.txt",
                                    "--camera", "02"]).exit_code == 0


def test_woodscape_json_fv_periphery_past_90(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    (tmp_path / "00000_FV.json").write_text(json.dumps(WOODSCAPE_FV_JSON))
    r = CliRunner().invoke(app, ["lut", "bake", "--calib", "00000_FV.json", "--size", "640x484",
                                 "--scales", "3", "--json"])
    assert r.exit_code == 0, r.stderr
    out = json.loads(r.stdout)
    table = lut.load(out["path"], expect=woodscape_fv(), size=(640, 484))
    assert table.calibration.extrinsics is not None
    z = table.rays(0)[..., 2]
    assert table.valid(0).all()
    assert (z[:, 0] < 0).any() and (z[:, -1] < 0).any()  # left and right edges see behind 90°
    assert out["scales"][0]["max_incidence_deg"] > 110
    assert np.isfinite(table.rays(2)).all()
