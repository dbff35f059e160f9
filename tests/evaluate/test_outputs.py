"""Predictions people use (issue 28, ``evaluate/outputs.py``): depth brought back to the input's size on
pixel centres, point clouds from the camera's rays that land on the synthetic world's surfaces, and
``urdn predict --input-size --side-by-side --video --ply`` on disk."""

from __future__ import annotations

import json

import cv2
import numpy as np
import pytest

from tests.hostile.harness import invoke
from urdn_cli.calib import read_camera
from urdn_cli.cameras import create
from urdn_cli.cameras.catalogue import kitti_raw_camera
from urdn_cli.data.synthetic.writer import SyntheticSequence, SynthOptions, make_setup, synthesize
from urdn_cli.evaluate.outputs import ply_bytes, points, read_ply, size_warnings, to_input_size
from urdn_cli.evaluate.predict import camera_difference

from .checkpoint_fixture import make_checkpoint


def _abs_rel(pred: np.ndarray, gt: np.ndarray) -> float:
    ok = (gt > 1e-3) & (gt < 80)
    return float(np.mean(np.abs(pred[ok] - gt[ok]) / gt[ok]))


@pytest.fixture(scope="module")
def frame(tmp_path_factory):
    """Frame 1 of a synthetic KITTI-lens recording at 288x96 (three times 96x32): its dense depth and
    distance, image, camera and T_world_from_cam."""
    out = tmp_path_factory.mktemp("outputs") / "rec"
    opts = SynthOptions(out=out, camera="kitti", layout="frames", size=(288, 96), sequences=1, frames=3, seed=2)
    synthesize(opts)
    opts = SynthOptions(out=out, camera="kitti", layout="frames", size=(288, 96), sequences=1, frames=3, seed=2,
                        fps=10.0)
    setup = make_setup(opts, "frames")
    seq = SyntheticSequence(opts, 0, 0, 2)
    gt = out / "ground_truth"
    return {"depth": np.load(gt / "dense_depth" / "000001.npy"),
            "distance": np.load(gt / "dense_distance" / "000001.npy"),
            "rgb": cv2.imread(str(out / "images" / "000001.png"))[..., ::-1],
            "camera": read_camera(out / "calibration.yaml"), "T": seq.pose(1) @ setup.raw.T_vehicle_from_cam}


@pytest.mark.slow  # the module's synthetic frame renders in about 4 s on the busy 2-core machine
def test_upsampled_depth_matches_the_ground_truth_as_well_as_the_training_size_one(frame):
    """A training-size prediction (the ground truth at 96x32, which is the 288x96 map's every third
    pixel from the second: the same rays, by the pixel-centre rule, times 5 % noise) brought back to
    288x96 scores within 0.01 abs rel of its own score at 96x32, and returns its own values at the
    training pixels' centres exactly (no half-pixel shift, no rescaling of the values)."""
    full = frame["depth"]
    gt_t = full[1::3, 1::3]
    assert gt_t.shape == (32, 96)
    rng = np.random.default_rng(0)
    pred_t = (gt_t * (1 + 0.05 * rng.standard_normal(gt_t.shape))).astype(np.float32)
    up = to_input_size(pred_t, (288, 96))
    assert up.shape == (96, 288)
    np.testing.assert_allclose(up[1::3, 1::3][1:-1, 1:-1], pred_t[1:-1, 1:-1], rtol=1e-5)
    e_train, e_up = _abs_rel(pred_t, gt_t), _abs_rel(up, full)
    assert 0.03 < e_train < 0.05
    assert e_up <= e_train + 0.01, (e_up, e_train)
    print(f"abs rel at 96x32 {e_train:.4f}, brought back to 288x96 {e_up:.4f}")
    # values rescaled by the size ratio, or a one-pixel shift, are told apart
    assert _abs_rel(3 * up, full) > 1.0
    assert _abs_rel(np.roll(up, 3, axis=1), full) > e_train + 0.01


@pytest.mark.slow  # the synthetic frame (shared with the test above)
def test_ply_points_of_a_perfect_predictor_land_on_the_world(frame, tmp_path):
    """Distance x ray (and depth / r_z x ray) through the calibration's rays: every point at its pixel's
    distance, and the points of the pixels that see the road (the plane z = 0 of the world) on it
    within 1 % of their distance; the colours are the image's."""
    cam, T = frame["camera"], frame["T"]
    xyz, idx = points(frame["distance"], "distance", cam)
    xyz_d, idx_d = points(frame["depth"], "depth", cam)
    assert np.array_equal(idx, idx_d) and len(idx) > 0.9 * cam.width * cam.height
    np.testing.assert_allclose(xyz_d, xyz, rtol=2e-4, atol=1e-4)
    path = tmp_path / "f.ply"
    path.write_bytes(ply_bytes(xyz, frame["rgb"].reshape(-1, 3)[idx]))
    pts, rgb = read_ply(path)
    assert np.array_equal(rgb, frame["rgb"].reshape(-1, 3)[idx])
    dist = np.linalg.norm(pts.astype(np.float64), axis=1)
    np.testing.assert_allclose(dist, frame["distance"].reshape(-1)[idx], rtol=1e-5)
    world = pts.astype(np.float64) @ T[:3, :3].T + T[:3, 3]
    # the pixels whose ray meets the road plane at the rendered distance see the road
    rays = (pts / dist[:, None]) @ T[:3, :3].T
    with np.errstate(divide="ignore", invalid="ignore"):
        t_plane = -T[2, 3] / rays[:, 2]
    road = (rays[:, 2] < -1e-3) & (np.abs(t_plane - dist) < 0.01 * dist)
    assert road.mean() > 0.2  # the lower part of a KITTI-like view
    assert np.all(np.abs(world[road, 2]) <= 0.01 * dist[road])
    assert np.median(np.abs(world[road, 2])) < 1e-3
    print(f"road pixels {road.mean():.2f}, largest |z| / distance {np.max(np.abs(world[road, 2]) / dist[road]):.2e}")


@pytest.mark.slow  # an untrained ResNet-18 on three 288x96 images and their outputs: about 2 s
def test_predict_writes_input_size_side_by_side_video_and_ply(tmp_path):
    cam = create("brown_conrady", width=1392, height=512, name="kitti_02", **dict(kitti_raw_camera().params))
    ckpt = make_checkpoint(tmp_path / "last.pt", cam, size=(96, 32))
    imgs = tmp_path / "imgs"
    imgs.mkdir()
    rng = np.random.default_rng(0)
    for i in range(3):
        cv2.imwrite(str(imgs / f"{i:03d}.png"), rng.integers(0, 255, (96, 288, 3), dtype=np.uint8))
    out, video = tmp_path / "out", tmp_path / "side.mp4"
    r = invoke("predict", imgs, "--checkpoint", ckpt, "--out", out, "--input-size", "--side-by-side", "--video",
               video, "--fps", "5", "--ply", "--json")
    assert r.exit_code == 0, r.stderr
    rep = json.loads(r.stdout)
    assert rep["video"] == str(video) and len(rep["files"]) == 3
    f = rep["files"][1]
    assert f["size"] == [288, 96] and np.load(f["npy"]).shape == (96, 288)
    assert cv2.imread(f["side"]).shape == (96, 576, 3)
    pts, rgb = read_ply(f["ply"])
    assert len(pts) == f["points"] > 0.9 * 288 * 96 and np.isfinite(pts).all() and (pts[:, 2] > 0).all()
    cap = cv2.VideoCapture(str(video))
    n = 0
    while cap.read()[0]:
        n += 1
    assert n == 3 and cap.get(cv2.CAP_PROP_FRAME_WIDTH) == 576
    # a video input: its frames, in order
    vw = cv2.VideoWriter(str(tmp_path / "in.mp4"), cv2.VideoWriter_fourcc(*"mp4v"), 5.0, (288, 96))
    for i in range(4):
        vw.write(cv2.imread(str(imgs / f"{i % 3:03d}.png")))
    vw.release()
    r = invoke("predict", tmp_path / "in.mp4", "--checkpoint", ckpt, "--out", tmp_path / "vout", "--input-size",
               "--json")
    assert r.exit_code == 0, r.stderr
    assert [np.load(f["npy"]).shape for f in json.loads(r.stdout)["files"]] == [(96, 288)] * 4
    # an output that is an input is refused before anything is written
    r = invoke("predict", imgs, "--checkpoint", ckpt, "--out", tmp_path / "out2", "--video", imgs / "000.png")
    assert r.exit_code == 2 and len(r.stderr.strip().splitlines()) == 1 and not (tmp_path / "out2").exists()


def test_an_input_of_another_shape_warns_and_lenses_compare_by_ray_angle(tmp_path):
    fish = create("kannala_brandt", width=128, height=96, fx=40.0, fy=40.0, cx=63.5, cy=47.5, k1=0.0, k2=0.0,
                  k3=0.0, k4=0.0, name="fish")
    img = tmp_path / "wide.png"
    cv2.imwrite(str(img), np.zeros((224, 608, 3), np.uint8))
    (w,) = size_warnings(fish, [img, img])
    assert w.startswith("2 image(s) are 608x224 (aspect 2.71) but the model's camera is 128x96 (aspect 1.33)")
    assert size_warnings(fish.scaled(608, 224), [img]) == []
    # the same pinhole as a rectilinear and as a brown_conrady without distortion: rays 0° apart; the
    # equidistant fisheye of the same focal length bends the corner rays by degrees
    pin = create("rectilinear", width=128, height=96, fx=40.0, fy=40.0, cx=63.5, cy=47.5)
    bc = create("brown_conrady", width=128, height=96, fx=40.0, fy=40.0, cx=63.5, cy=47.5, k1=0.0, k2=0.0, p1=0.0,
                p2=0.0, k3=0.0)
    d = camera_difference(pin, bc)
    assert d["max_ray_angle_deg"] < 1e-3 and d["focal_ratio"] is None and not d["same_model"]
    d = camera_difference(pin, fish)
    r = np.hypot(63.5, 47.5) / 40.0  # the corner's radius in focal lengths
    assert d["max_ray_angle_deg"] == pytest.approx(np.degrees(r - np.arctan(r)), rel=0.01)
