"""End to end on `urdn synth` datasets: the synthetic dense ground truth, given as predictions, agrees
with the LiDAR ground truth projected through each camera (KITTI raw and rectified, WoodScape fisheye),
which checks the whole chain of frames, lens models and pixel conventions; against itself it is exact."""

import json

import numpy as np
import pytest
from typer.testing import CliRunner

from urdn_cli import data
from urdn_cli.cli.main import app

pytestmark = pytest.mark.slow  # module fixtures synthesise KITTI and WoodScape datasets (~4 s)


def _synth(out, camera, size):
    r = CliRunner().invoke(app, ["synth", str(out), "--camera", camera, "--sequences", "2", "--frames", "3",
                                 "--size", size, "--lidar-step", "0.5", "--json"])
    assert r.exit_code == 0, r.stderr
    return out


@pytest.fixture(scope="module")
def kitti(tmp_path_factory):
    return _synth(tmp_path_factory.mktemp("s") / "kitti", "kitti", "348x128")


@pytest.fixture(scope="module")
def woodscape(tmp_path_factory):
    return _synth(tmp_path_factory.mktemp("s") / "ws", "woodscape_fv", "320x240")


def _dense_predictions(root, out, raw, key):
    lines = data.read_split(data.split_path(root, "eigen", "test"))
    fps = [data.frame_paths(root, ln, raw=raw) for ln in lines]
    arr = np.stack([np.load(getattr(fp, key)) for fp in fps]).astype(np.float32)
    np.savez(out, depth=arr, files=np.array([str(ln) for ln in lines]))
    return out


def _eval(*args):
    r = CliRunner().invoke(app, ["eval", *map(str, args), "--no-cache", "--json"])
    assert r.exit_code == 0, r.stderr
    return json.loads(r.stdout)


@pytest.mark.parametrize("camera", ["raw", "rectified"])
def test_kitti_dense_agrees_with_lidar(kitti, tmp_path, camera):
    pred = _dense_predictions(kitti, tmp_path / "p.npz", camera == "raw", "dense_depth")
    centre = _eval("--data", kitti, "--predictions", pred, "--camera", camera, "--rounding", "centre")
    mono = _eval("--data", kitti, "--predictions", pred, "--camera", camera)
    assert mono["ground_truth"]["pixel_rounding"] == "kitti" and centre["ground_truth"]["pixel_rounding"] == "centre"
    m = centre["metrics"]
    # raw: camera z-depth, so only depth edges differ; rectified: Monodepth2's vel_depth is the LiDAR's
    # forward x, 0.27 m off the camera's z, hence the larger abs_rel
    assert m["a1"] > 0.97 and m["abs_rel"] < (0.03 if camera == "raw" else 0.07)
    # urdn synth renders with urdn's pixel centres: Monodepth2's round−1 is one pixel off
    assert mono["metrics"]["abs_rel"] > m["abs_rel"]


@pytest.mark.parametrize("camera", ["raw", "rectified"])
def test_dense_ground_truth_against_itself_is_exact(kitti, tmp_path, camera):
    pred = _dense_predictions(kitti, tmp_path / "p.npz", camera == "raw", "dense_depth")
    rep = _eval("--data", kitti, "--predictions", pred, "--camera", camera, "--gt", "dense")
    assert rep["ground_truth"]["source"] == "dense"
    assert rep["metrics"]["abs_rel"] == 0 and rep["metrics"]["rmse"] == 0 and rep["metrics"]["a1"] == 1


def test_woodscape_fisheye_distance(woodscape, tmp_path):
    pred = _dense_predictions(woodscape, tmp_path / "p.npz", True, "dense_distance")
    rep = _eval("--data", woodscape, "--predictions", pred)
    gt = rep["ground_truth"]
    assert gt["value"] == "distance" and gt["fisheye"] and gt["camera"] == "raw" and gt["pixel_rounding"] == "centre"
    assert rep["max_depth"] == 40 and rep["crop"] is None and rep["layout"] == "woodscape"
    # the roof LiDAR sees past objects that hide the background from the bumper camera (parallax), so
    # the agreement is lower than KITTI's, but the geometry holds: most points match to 25 %
    assert rep["metrics"]["a1"] > 0.8
    exact = _eval("--data", woodscape, "--predictions", pred, "--gt", "dense")
    assert exact["metrics"]["abs_rel"] == 0 and exact["metrics"]["a1"] == 1


def test_woodscape_has_no_rectified_camera(woodscape, tmp_path):
    pred = _dense_predictions(woodscape, tmp_path / "p.npz", True, "dense_distance")
    r = CliRunner().invoke(app, ["eval", "--data", str(woodscape), "--predictions", str(pred), "--camera", "rectified"])
    assert r.exit_code == 2 and "rectified needs a KITTI layout" in r.stderr


def test_min_depth_above_the_fisheye_default_cap(woodscape, tmp_path):
    pred = _dense_predictions(woodscape, tmp_path / "p.npz", True, "dense_distance")
    r = CliRunner().invoke(app, ["eval", "--data", str(woodscape), "--predictions", str(pred), "--min-depth", "50",
                                 "--no-cache"])
    assert r.exit_code == 2 and len(r.stderr.strip().splitlines()) == 1 and "--min-depth" in r.stderr


def test_woodscape_checkpoint_eval(woodscape, tmp_path):
    from urdn_cli.calib import read_camera

    from .checkpoint_fixture import make_checkpoint

    line = data.read_split(data.split_path(woodscape, "eigen", "test"))[0]
    cam = read_camera(data.frame_paths(woodscape, line).calib_dir)
    ck = make_checkpoint(tmp_path / "fe.pt", cam, size=(128, 96), output="distance")
    rep = _eval("--data", woodscape, "--checkpoint", ck, "--batch", "2")
    assert rep["evaluated"]["camera_model"] == "polynomial" and rep["evaluated"]["output"] == "distance"
    assert rep["ground_truth"]["value"] == "distance" and rep["max_depth"] == 40 and rep["crop"] is None
    # an untrained net predicts ~10 m everywhere, the fisheye sees road 1-3 m away: a real, poor score
    assert 0.5 < rep["metrics"]["abs_rel"] < 20 and 0 < rep["metrics"]["a1"] < 0.5
