"""End to end from calibration files in their own formats (fixtures written here with the real
numbers): KITTI raw calib_cam_to_cam.txt camera 02 and a WoodScape FV JSON."""

from __future__ import annotations

import json

import numpy as np
from typer.testing import CliRunner

from urdn_cli import lut
from urdn_cli.cli.main import app

from ..calib.fixtures import KITTI_CAM_TO_CAM
from .fixtures import kitti02, woodscape_fv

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
