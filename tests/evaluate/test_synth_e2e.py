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
    default = _eval("--data", kitti, "--predictions", pred, "--camera", camera)
    centre = _eval("--data", kitti, "--predictions", pred, "--camera", camera, "--rounding", "centre")
    mono = _eval("--data", kitti, "--predictions", pred, "--camera", camera, "--rounding", "kitti")
    # one convention per protocol: Monodepth2's round − 1 for rectified LiDAR maps, urdn's round for raw
    assert default["ground_truth"]["pixel_rounding"] == ("centre" if camera == "raw" else "kitti")
    assert default["metrics"] == (centre if camera == "raw" else mono)["metrics"]
    # Garg's crop: of the rectified image, or the raw pixels whose rays fall in it
    assert (default["mask"], default["crop"]) == ("garg", "garg_rays" if camera == "raw" else "garg")
    m = centre["metrics"]
    # raw: camera z-depth, so only depth edges differ; rectified: Monodepth2's vel_depth is the LiDAR's
    # forward x, 0.27 m off the camera's z, hence the larger abs_rel
    assert m["a1"] > 0.97 and m["abs_rel"] < (0.03 if camera == "raw" else 0.07)
    # urdn synth renders with urdn's pixel centres: Monodepth2's round−1 is one pixel off
    assert mono["metrics"]["abs_rel"] > m["abs_rel"]


def _benchmark_split(root):
    """``splits/eigen_benchmark/test_files.txt``: the eigen test lines, with Monodepth2's unpadded frame numbers."""
    lines = data.read_split(data.split_path(root, "eigen", "test"))
    d = root / "splits" / "eigen_benchmark"
    d.mkdir(exist_ok=True)
    (d / "test_files.txt").write_text("".join(f"{ln.folder} {ln.frame} {ln.side}\n" for ln in lines))
    return lines


def _lifted_points_land_on_the_dense_render(root, value: str) -> None:
    """Before rounding to a pixel, every improved-ground-truth pixel lifted through the rectified camera and
    projected through the raw lens lands on the raw render's own ``value`` (depth or distance) at its own
    coordinate (bilinear), and half a pixel off is worse: the two cameras' pixel conventions agree."""
    import cv2

    from urdn_cli.data.layouts import kitti_raw as KR
    from urdn_cli.evaluate import groundtruth as G
    from urdn_cli.evaluate import kitti_protocol as KP
    from urdn_cli.evaluate import sources as S

    lines = data.read_split(data.split_path(root, "eigen_benchmark", "test"))
    fps = S.frame_paths(root, lines, raw=True, layout="kitti")
    calib = KR.KittiCalib()
    for fp in fps:
        c = calib.get(fp.calib_dir, fp.camera_id, "raw")
        dense = np.load(fp.dense_depth if value == "depth" else fp.dense_distance).astype(np.float32)
        pts = KP.rectified_to_velo(KP.lift_rectified(G.read_depth_png(fp.improved_gt), c["p_rect"], 0), c["r_rect"],
                                   c["cam_from_velo"])
        xyz = pts @ c["raw_extrinsic"][:3, :3].T + c["raw_extrinsic"][:3, 3]
        want = xyz[:, 2] if value == "depth" else np.linalg.norm(xyz, axis=1)
        uv, ok = c["raw_camera"].project(xyz)

        def err(du, dv, uv=uv, ok=ok, want=want, dense=dense):
            at = cv2.remap(dense, (uv[:, 0] + du).astype(np.float32)[None], (uv[:, 1] + dv).astype(np.float32)[None],
                           cv2.INTER_LINEAR)[0]
            sel = ok & (at > 0)
            return float(np.median(np.abs(want[sel] - at[sel]) / at[sel]))

        assert err(0, 0) < 2e-3 and min(err(0.5, 0), err(-0.5, 0), err(0, 0.5), err(0, -0.5)) > 1.5 * err(0, 0)


def test_improved_ground_truth_lifted_into_the_raw_camera_lands_on_its_dense_depth(kitti, tmp_path):
    from urdn_cli.evaluate import sources as S

    lines = _benchmark_split(kitti)
    pred = _dense_predictions(kitti, tmp_path / "p.npz", True, "dense_depth")
    rep = _eval("--data", kitti, "--split", "eigen_benchmark", "--predictions", pred, "--camera", "raw")
    gt = rep["ground_truth"]
    assert (gt["source"], gt["camera"], gt["value"], gt["pixel_rounding"]) == ("improved", "raw", "depth", "centre")
    assert rep["mask"] == "positive" and rep["crop"] is None and rep["n_images"] == len(lines)
    # the rectified camera's map, lifted and projected through the raw lens: on the raw render's own depth
    assert rep["metrics"]["a1"] > 0.97 and rep["metrics"]["abs_rel"] < 0.03
    path = data.split_path(kitti, "eigen_benchmark", "test")
    fps = S.frame_paths(kitti, lines, raw=True, layout="kitti")
    lifted = S.build_groundtruth(kitti, path, lines, fps, "improved", "raw", "kitti", None, False)
    lidar = S.build_groundtruth(kitti, path, lines, fps, "velodyne", "raw", "kitti", None, False)
    for fp, m, lm in zip(fps, lifted.maps, lidar.maps, strict=True):
        dense = np.load(fp.dense_depth).astype(np.float32)
        at = dense.reshape(-1)[m.index]
        rel = np.abs(m.value - at)[at > 0] / at[at > 0]
        assert m.shape == lm.shape == dense.shape and np.median(rel) < 5e-3 and np.mean(rel < 0.05) > 0.97
        assert m.index.size > 3 * lm.index.size  # a dense map of the rectified view, not a LiDAR sweep
    _lifted_points_land_on_the_dense_render(kitti, "depth")
    # the same points scored rectified: the PNG as it is (Monodepth2), on its own pixels (its 1/256 m steps,
    # and predictions clamped to 80 m where the map holds more, are all that is left)
    rect = _eval("--data", kitti, "--split", "eigen_benchmark", "--predictions",
                 _dense_predictions(kitti, tmp_path / "r.npz", False, "dense_depth"), "--camera", "rectified")
    assert rect["ground_truth"]["pixel_rounding"] == "png" and rect["metrics"]["abs_rel"] < 0.01


def test_improved_ground_truth_of_a_fisheye_on_the_kitti_layout(tmp_path):
    # WoodScape's front lens on KITTI's camera-02 mount (calib_cam_02.yaml beside KITTI's text): distance
    root = tmp_path / "fk"
    r = CliRunner().invoke(app, ["synth", str(root), "--layout", "kitti", "--camera", "woodscape_fv", "--sequences",
                                 "1", "--frames", "3", "--size", "160x120", "--lidar-step", "1.0", "--json"])
    assert r.exit_code == 0, r.stderr
    lines = _benchmark_split(root)
    _lifted_points_land_on_the_dense_render(root, "distance")
    pred = _dense_predictions(root, tmp_path / "p.npz", True, "dense_distance")
    rep = _eval("--data", root, "--split", "eigen_benchmark", "--predictions", pred, "--camera", "raw", "--mask",
                "range")
    gt = rep["ground_truth"]
    assert (gt["source"], gt["value"], gt["fisheye"]) == ("improved", "distance", True)
    assert rep["n_images"] == len(lines)
    # at 160×120 a fisheye pixel spans ~1.2°: nearest-pixel rounding at depth edges is what is left
    assert rep["metrics"]["a1"] > 0.9 and rep["metrics"]["abs_rel"] < 0.1


def test_raw_checkpoint_scored_on_eigen_benchmark(kitti, tmp_path):
    from urdn_cli.calib import read_camera

    from .checkpoint_fixture import make_checkpoint

    lines = _benchmark_split(kitti)
    cam = read_camera(data.frame_paths(kitti, lines[0]).calib_dir / "calib_cam_to_cam.txt", camera="02")
    ck = make_checkpoint(tmp_path / "raw.pt", cam, size=(128, 64))
    rep = _eval("--data", kitti, "--split", "eigen_benchmark", "--checkpoint", ck, "--batch", "2")
    assert rep["evaluated"]["camera_model"] == "brown_conrady" and rep["n_images"] == len(lines)
    gt = rep["ground_truth"]
    assert (gt["source"], gt["camera"], gt["value"]) == ("improved", "raw", "depth") and rep["mask"] == "positive"
    # an untrained net: a real, poor score on every lifted point
    assert 0.2 < rep["metrics"]["abs_rel"] < 20 and all(np.isfinite(v) for v in rep["metrics"].values())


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
