"""The lens zoo (``urdn synth --lens-zoo N``): seeded draws inside the documented ranges, every family,
calibrations that read back through ``urdn calib show``, and each lens's LiDAR on its own dense ground truth."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
from typer.testing import CliRunner

from urdn_cli.calib import read_camera
from urdn_cli.cli.main import app
from urdn_cli.data import kitti as K
from urdn_cli.data.layouts import woodscape as WL
from urdn_cli.data.synthetic.lens_zoo import (
    FAMILIES,
    FOCAL_SPREAD,
    HFOV_LIMITS,
    PRINCIPAL_SPREAD,
    RANGES,
    draw_lenses,
    measured_hfov,
)

from .test_geometry import _inverse_depth_bilinear


def test_draws_are_seeded_inside_the_ranges_and_cover_every_family():
    W, H = 160, 120
    lenses = draw_lenses(12, (W, H), seed=3)
    assert [x.camera.params for x in lenses] == [x.camera.params for x in draw_lenses(12, (W, H), seed=3)]
    assert [x.camera.params for x in lenses] != [x.camera.params for x in draw_lenses(12, (W, H), seed=4)]
    assert {x.family for x in lenses[:6]} == set(FAMILIES) == {x.family for x in lenses[6:]}
    for lens in lenses:
        cam, p = lens.camera, lens.camera.params
        assert cam.model == lens.family and (cam.width, cam.height) == (W, H)
        assert HFOV_LIMITS[0] <= lens.hfov_deg <= HFOV_LIMITS[1]
        # the family's field of view, moved by at most the focal spread
        lo, hi = RANGES[lens.family]["hfov"]
        assert lo * (1 - FOCAL_SPREAD) - 1 < lens.hfov_deg < min(hi * (1 + FOCAL_SPREAD), HFOV_LIMITS[1]) + 1e-9
        for k, (a, b) in RANGES[lens.family].items():
            if k in p:
                assert a <= p[k] <= b, (lens.name, k)
        assert abs(p["cx"] - (W - 1) / 2) <= PRINCIPAL_SPREAD * W and abs(p["cy"] - (H - 1) / 2) <= PRINCIPAL_SPREAD * H
        _, ok = cam.unproject(cam.pixel_grid())
        assert np.asarray(ok).mean() >= 0.9


def test_measured_field_of_view_of_a_pinhole_is_the_two_edge_angles():
    lens = next(x for x in draw_lenses(6, (160, 120), seed=1) if x.family == "rectilinear")
    p = lens.camera.params
    want = math.degrees(math.atan((p["cx"] + 0.5) / p["fx"]) + math.atan((160 - 0.5 - p["cx"]) / p["fx"]))
    assert measured_hfov(lens.camera) == pytest.approx(want, rel=1e-9)


@pytest.mark.slow  # six small syntheses (~3 s)
def test_zoo_calibrations_read_back_and_each_lidar_lands_on_its_dense_ground_truth(tmp_path):
    out = tmp_path / "zoo"
    r = CliRunner().invoke(app, ["synth", str(out), "--lens-zoo", "6", "--size", "64x48", "--sequences", "1",
                                 "--frames", "3", "--lidar-step", "1.44", "--seed", "2", "--json"])
    assert r.exit_code == 0, r.output
    summary = json.loads(r.stdout)
    index = json.loads((out / "lenses.json").read_text())
    assert index["lenses"] == summary["lenses"] and len(index["lenses"]) == 6
    assert {x["family"] for x in index["lenses"]} == set(FAMILIES)
    sweeps = []
    for row in index["lenses"]:
        shown = CliRunner().invoke(app, ["calib", "show", str(out / row["calibration"]), "--json"])
        assert shown.exit_code == 0, shown.output
        cam = json.loads(shown.stdout)
        assert cam["model"] == row["family"] and [cam["width"], cam["height"]] == row["size"] == [64, 48]
        assert cam["params"] == pytest.approx(row["params"], rel=1e-12)
        assert cam["hfov_deg"] == pytest.approx(row["hfov_deg"], rel=1e-6)
        # the dataset's own per-image calibration (with its mount) is the same lens
        root = out / row["dataset"]
        iid = "00001_FV"
        lens = read_camera(WL.calibration_path(root, iid))
        assert lens.model == row["model"] and lens.params == pytest.approx(row["params"], rel=1e-12)
        T_vehicle_from_cam = np.asarray(lens.extrinsics["T_ref_from_cam"], dtype=np.float64)
        pts = K.read_velodyne(root / f"synthetic_gt/lidar/{iid}.bin")
        sweeps.append(pts)
        Xc = (np.c_[pts[:, :3], np.ones(len(pts))] @ np.linalg.inv(T_vehicle_from_cam).T)[:, :3]
        uv, valid = lens.project(Xc)
        keep = valid & (np.linalg.norm(Xc, axis=1) > 1.0)
        gt = np.load(root / f"synthetic_gt/dense_distance/{iid}.npy")
        d = _inverse_depth_bilinear(gt, uv[keep], smooth=0.1)  # depth edges left out
        seen = d > 0
        rng = np.linalg.norm(Xc[keep], axis=1)
        rel = np.abs(d[seen] - rng[seen]) / rng[seen]
        assert seen.sum() > 500, row["name"]
        assert (rel < 0.01).mean() >= 0.95, row["name"]
    # one world: every lens's dataset holds the same LiDAR sweep (same streets, mount and capture times)
    assert all(np.array_equal(s, sweeps[0]) for s in sweeps[1:])


@pytest.mark.parametrize("args, problem", [
    (["--lens-zoo", "65"], "--lens-zoo must be 1..64 lenses, got 65"),
    (["--lens-zoo", "2", "--camera", "kitti"], "--lens-zoo draws its own lenses"),
    (["--lens-zoo", "2", "--frames", "1"], "--frames must be at least 3"),  # refused inside the first lens's synthesis
])
def test_bad_zoo_options_are_one_line_and_write_nothing(tmp_path, args, problem):
    r = CliRunner().invoke(app, ["synth", str(tmp_path / "zoo"), "--size", "64x48", *args])
    assert r.exit_code == 2
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and problem in lines[0] and "Traceback" not in r.stderr
    assert not any(tmp_path.iterdir())
