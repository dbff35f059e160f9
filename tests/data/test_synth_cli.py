"""`urdn synth` through the CLI: outputs, determinism, file formats, bad input (exit 2, nothing left)."""

from __future__ import annotations

import json
import re

import numpy as np
import pytest
from typer.testing import CliRunner

from urdn_cli.calib.kitti import read_kitti_calib, velo_to_cam
from urdn_cli.cli.main import app
from urdn_cli.data import open_dataset
from urdn_cli.data.synthetic import presets as P
from urdn_cli.data.synthetic.writer import kitti_cam_to_cam_text, kitti_velo_to_cam_text

SMALL = ["--sequences", "1", "--frames", "3", "--lidar-step", "1.44"]


def _run(*args):
    return CliRunner().invoke(app, ["synth", *map(str, args)])


@pytest.mark.slow  # two syntheses (~2 s)
def test_synth_kitti_json_and_determinism(tmp_path):
    a, b, c = tmp_path / "a", tmp_path / "b", tmp_path / "c"
    r = _run(a, "--size", "116x43", "--seed", "4", "--json", *SMALL)
    assert r.exit_code == 0, r.stderr
    summary = json.loads(r.stdout)
    assert summary["layout"] == "kitti" and summary["camera"]["model"] == "brown_conrady"
    assert summary["camera"]["width"] == 116 and summary["rendered"] == 3 + 5
    assert summary["rectified_camera"]["width"] == round(1242 * 116 / 1392)
    assert _run(b, "--size", "116x43", "--seed", "4", "--json", *SMALL).exit_code == 0
    assert _run(c, "--size", "116x43", "--seed", "5", "--json", *SMALL).exit_code == 0
    files = sorted(p.relative_to(a) for p in a.rglob("*") if p.is_file())
    assert files == sorted(p.relative_to(b) for p in b.rglob("*") if p.is_file())
    for rel in files:
        assert (a / rel).read_bytes() == (b / rel).read_bytes(), rel
    img = "2011_09_26/2011_09_26_drive_0001_sync/image_02/data/0000000001.png"
    assert (a / img).read_bytes() != (c / img).read_bytes()
    assert not list(tmp_path.glob(".*partial*"))


def test_synth_human_output_and_woodscape_layout(tmp_path):
    out = tmp_path / "ws"
    r = _run(out, "--camera", "woodscape_fv", "--size", "96x73", *SMALL)
    assert r.exit_code == 0, r.stderr
    assert "synthetic woodscape dataset" in r.stdout and "polynomial 96x73" in r.stdout
    for rel in ("rgb_images/00000_FV.png", "previous_images/00000_FV_prev.png",
                "calibration_data/calibration/00000_FV.json", "vehicle_data/rgb_images/00002_FV.json",
                "vehicle_data/previous_images/00002_FV.json", "synthetic_gt/dense_depth/00002_FV.npy",
                "synthetic_gt/dense_distance/00002_FV.npy", "synthetic_gt/lidar/00002_FV.bin",
                "splits/eigen/train_files.txt"):
        assert (out / rel).is_file(), rel
    assert (out / "splits/eigen/train_files.txt").read_text() == "00001_FV\n"
    depth = np.load(out / "synthetic_gt/dense_depth/00001_FV.npy")
    dist = np.load(out / "synthetic_gt/dense_distance/00001_FV.npy")
    assert depth.dtype == np.float32 and depth.shape == (73, 96)
    assert (depth <= dist + 1e-4).all() and (dist > 0).mean() > 0.5  # sky is 0
    assert ((dist > 0) & (depth == 0)).any()  # rays past 90°: a distance but no z-depth


def test_fisheye_rays_past_90_degrees_hit_the_world(tmp_path):
    """190° WoodScape lens: pixels whose ray is more than 90° off the axis see the road and buildings."""
    out = tmp_path / "ws"
    assert _run(out, "--camera", "woodscape_fv", "--size", "128x97", *SMALL).exit_code == 0
    cam = P.woodscape_camera().scaled(128, 97)
    rays, ok = cam.unproject(cam.pixel_grid())
    dist = np.load(out / "synthetic_gt/dense_distance/00001_FV.npy")
    wide = ok & (rays[..., 2] < -0.02)
    assert wide.sum() > 50
    assert (dist[wide] > 0).mean() > 0.5


def test_calibration_text_is_kittis(tmp_path):
    """At KITTI's size the written files hold KITTI's numbers, in KITTI's own line format."""
    text = kitti_cam_to_cam_text(P.KITTI_CAM)
    line = re.compile(r"^[A-Za-z_0-9]+: (-?\d\.\d{6}e[+-]\d\d ?)+$")
    lines = text.splitlines()
    assert lines[0] == "calib_time: 09-Jan-2012 13:57:47" and lines[1] == "corner_dist: 9.950000e-02"
    assert all(line.match(x) for x in lines[2:]) and len(lines) == 2 + 4 * 8
    assert "K_02: 9.597910e+02 0.000000e+00 6.960217e+02 0.000000e+00 9.569251e+02 2.241806e+02" in text
    assert "P_rect_02: 7.215377e+02 0.000000e+00 6.095593e+02 4.485728e+01 0.000000e+00 7.215377e+02" in text
    (tmp_path / "calib_cam_to_cam.txt").write_text(text)
    (tmp_path / "calib_velo_to_cam.txt").write_text(kitti_velo_to_cam_text())
    c = read_kitti_calib(tmp_path / "calib_cam_to_cam.txt")
    np.testing.assert_array_equal(c["D_02"], [-3.691481e-01, 1.968681e-01, 1.353473e-03, 5.677587e-04, -6.770705e-02])
    T = velo_to_cam(tmp_path / "calib_velo_to_cam.txt")
    np.testing.assert_allclose(T[:3, 3], [-4.069766e-03, -7.631618e-02, -2.717806e-01])


def test_scaled_calibration_describes_the_written_images(tmp_path):
    import cv2

    out = tmp_path / "k"
    assert _run(out, "--size", "232x85", *SMALL).exit_code == 0
    c = read_kitti_calib(out / "2011_09_26/calib_cam_to_cam.txt")
    raw = cv2.imread(str(out / "2011_09_26/2011_09_26_drive_0001_extract/image_02/data/0000000000.png"))
    rect = cv2.imread(str(out / "2011_09_26/2011_09_26_drive_0001_sync/image_02/data/0000000000.png"))
    assert (raw.shape[1], raw.shape[0]) == tuple(c["S_02"].astype(int)) == (232, 85)
    assert (rect.shape[1], rect.shape[0]) == tuple(c["S_rect_02"].astype(int))
    sx = 232 / 1392
    assert c["K_02"][0] == pytest.approx(959.791 * sx, rel=1e-6)
    assert c["K_02"][2] == pytest.approx((696.0217 + 0.5) * sx - 0.5, rel=1e-6)
    # P' = S·P with S = [[sx, 0, (sx − 1)/2], [0, sy, (sy − 1)/2], [0, 0, 1]]: fx·baseline and tz terms
    assert c["P_rect_02"][3] == pytest.approx(44.85728 * sx + (sx - 1) / 2 * 2.745884e-03, rel=1e-6)
    ds = open_dataset(out, "eigen", "test", size=(232, 85), raw=True)
    assert ds.camera.params["fx"] == pytest.approx(c["K_02"][0], rel=1e-6)


def test_synth_any_calibration_file(tmp_path):
    """--camera FILE: a double-sphere calibration renders; the KITTI layout keeps it as native YAML."""
    from urdn_cli.calib import write_camera
    from urdn_cli.cameras import create

    cam = create("double_sphere", width=160, height=100, fx=70.0, fy=70.0, cx=79.5, cy=49.5, xi=-0.2, alpha=0.6)
    f = write_camera(cam, tmp_path / "ds.yaml")
    out = tmp_path / "k"
    r = _run(out, "--camera", f, "--json", *SMALL)
    assert r.exit_code == 0, r.stderr
    assert (out / "2011_09_26/calib_cam_02.yaml").is_file()
    ds = open_dataset(out, "eigen", "train", size=(80, 50), raw=True)
    assert ds.camera.model == "double_sphere" and ds.camera.params["fx"] == pytest.approx(35.0)
    item = ds[0]
    assert item["color"].shape == (3, 3, 50, 80) and float(item["color"].std()) > 0.05


@pytest.mark.parametrize("args, message", [
    (["--camera", "nope.yaml"], "no such camera preset or calibration file"),
    (["--size", "12by4"], "--size must be WxH"),
    (["--frames", "2"], "--frames must be at least 3"),
    (["--layout", "nuscenes"], "--layout must be one of woodscape, woodscape_release, kitti, odometry, frames"),
    (["--lidar-step", "0"], "--lidar-step must be in"),
])
def test_bad_input_exits_2_with_one_line(tmp_path, args, message):
    out = tmp_path / "o"
    r = _run(out, *args)
    assert r.exit_code == 2
    err = r.stderr.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("error: ") and message in err[0]
    assert "Traceback" not in r.stderr
    assert not out.exists() and not list(tmp_path.glob(".*partial*"))


def test_existing_output_is_not_overwritten(tmp_path):
    out = tmp_path / "o"
    out.mkdir()
    (out / "keep.txt").write_text("mine")
    r = _run(out, *SMALL)
    assert r.exit_code == 2 and "output exists and is not empty" in r.stderr
    assert (out / "keep.txt").read_text() == "mine" and len(list(out.iterdir())) == 1


def test_defaults_come_from_urdn_toml(tmp_path, monkeypatch):
    (tmp_path / "urdn.toml").write_text('[workspace]\ndata = "ds"\n[synth]\nsize = "96x36"\nframes = 3\n'
                                        'sequences = 1\nlidar_step = 2.0\nseed = 9\n')
    monkeypatch.chdir(tmp_path)
    r = CliRunner().invoke(app, ["synth", "--json", "--frames", "4"])
    assert r.exit_code == 0, r.stderr
    s = json.loads(r.stdout)
    assert s["out"] == str(tmp_path / "ds") and s["seed"] == 9 and s["frames"] == 4  # flag beats file
    assert s["camera"]["width"] == 96
    (tmp_path / "urdn.toml").write_text("[synth]\nsizes = 3\n")
    r = CliRunner().invoke(app, ["synth", "x"])
    assert r.exit_code == 2 and "unknown key 'sizes'" in r.stderr
    (tmp_path / "urdn.toml").write_text("[synth]\n")
    r = CliRunner().invoke(app, ["synth"])
    assert r.exit_code == 2 and "give OUT" in r.stderr


@pytest.mark.slow  # worker processes / a stereo synthesis: 3-4 s
def test_stereo_writes_camera_03(tmp_path):
    """--stereo: image_03 from KITTI's camera 03 (0.54 m to the right); 'r' lines read image_03, and the
    LiDAR lands on its rectified dense depth through P_rect_03 (whose baseline term has the other sign)."""
    from urdn_cli.data import SplitLine, frame_paths
    from urdn_cli.data import kitti as K
    from urdn_cli.data.layouts import kitti_raw as KL

    out = tmp_path / "k"
    r = _run(out, "--stereo", "--size", "348x128", "--sequences", "1", "--frames", "4", "--lidar-step", "0.72",
             "--json")
    assert r.exit_code == 0, r.stderr
    assert json.loads(r.stdout)["rendered"] == 2 * (4 + 6)
    drive = out / "2011_09_26/2011_09_26_drive_0001"
    assert (out / "splits/eigen/train_files.txt").read_text().split("\n")[:2] == [
        "2011_09_26/2011_09_26_drive_0001_sync 0000000001 l", "2011_09_26/2011_09_26_drive_0001_sync 0000000001 r"]
    ds = open_dataset(out, "eigen", "train", size=(174, 64), raw=True)
    assert len(ds) == 4
    right = [i for i in range(len(ds)) if ds[i]["line"].endswith(" r")]
    assert len(right) == 2
    fp = frame_paths(out, SplitLine("2011_09_26/2011_09_26_drive_0001_sync", 1, "r"), raw=False)
    assert fp.image == drive.with_name(drive.name + "_sync") / "image_03/data/0000000001.png"
    cam3 = KL.kitti_camera(out / "2011_09_26", "03", raw=True)
    assert cam3.params["fx"] == pytest.approx(903.7596 * 348 / 1392, rel=1e-6)
    c = read_kitti_calib(out / "2011_09_26/calib_cam_to_cam.txt")
    R0 = np.eye(4)
    R0[:3, :3] = c["R_rect_00"].reshape(3, 3)
    M = c["P_rect_03"].reshape(3, 4) @ R0 @ velo_to_cam(out / "2011_09_26/calib_velo_to_cam.txt")
    pts = K.read_velodyne(fp.velodyne)
    X = np.c_[pts[:, :3], np.ones(len(pts))] @ M.T
    keep = X[:, 2] > 1.0
    uv, z = X[keep, :2] / X[keep, 2:3], X[keep, 2]
    gt = np.load(fp.dense_depth)
    u, v = np.rint(uv[:, 0]).astype(int), np.rint(uv[:, 1]).astype(int)
    inside = (u >= 0) & (u < gt.shape[1]) & (v >= 0) & (v < gt.shape[0])
    rel = np.abs(gt[v[inside], u[inside]] - z[inside]) / z[inside]
    assert inside.sum() > 1000 and np.median(rel) < 0.01
    # the left image's depth at those pixels is off: the cameras are half a metre apart
    gl = np.load(frame_paths(out, SplitLine("2011_09_26/2011_09_26_drive_0001_sync", 1, "l"), raw=False).dense_depth)
    rel_l = np.abs(gl[v[inside], u[inside]] - z[inside]) / z[inside]
    assert np.median(rel_l) > 3 * np.median(rel)
