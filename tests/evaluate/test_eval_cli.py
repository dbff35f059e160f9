"""``urdn eval`` end to end on synthetic KITTI-layout splits: equal to Monodepth2's export + evaluate
(rectified and raw), the cache, the report files, and bad input (exit 2, one line)."""

import csv
import json

import cv2
import numpy as np
import pytest
from typer.testing import CliRunner

from urdn_cli.cameras import create
from urdn_cli.cli.main import app
from urdn_cli.evaluate.metrics import METRICS

from . import kitti_fixture as K
from . import monodepth2_reference as md2
from .checkpoint_fixture import make_checkpoint

N = 3


def _layout(root, images=False, n=N, seed=11):
    rng = np.random.default_rng(seed)
    lines = K.write_layout(root, [K.street_scan(rng, beams=64, azimuths=900) for _ in range(n)], images=images)
    disp = K.disparities_from_gt(md2.export_gt_depths(lines, str(root)), rng)
    np.save(root / "disp.npy", disp)
    return lines, disp


def _eval(*args):
    r = CliRunner().invoke(app, ["eval", *map(str, args)])
    return r


@pytest.fixture(scope="module")
def kitti(tmp_path_factory):
    root = tmp_path_factory.mktemp("kitti")
    lines, disp = _layout(root)
    return root, lines, disp


@pytest.mark.parametrize("camera", ["rectified", "raw"])
def test_cli_equals_monodepth2(kitti, tmp_path, camera):
    root, lines, disp = kitti
    # rectified: Monodepth2's eigen protocol as it is; raw: the same projection chain (its rounding, asked
    # for) scored on every pixel (Monodepth2's non-eigen mask), since Garg's crop of a raw camera is urdn's
    split = "eigen" if camera == "rectified" else "eigen_benchmark"
    ref, med, std = md2.evaluate(md2.export_gt_depths(lines, str(root), raw=camera == "raw"), disp, split,
                                 median_scaling=True, return_ratios=True)
    extra = () if camera == "rectified" else ("--rounding", "kitti", "--mask", "positive")
    r = _eval("--data", root, "--predictions", root / "disp.npy", "--kind", "disparity", "--camera", camera,
              "--median-scaling", "--cache-dir", tmp_path / "cache", "--json", *extra)
    assert r.exit_code == 0, r.stderr
    rep = json.loads(r.stdout)
    np.testing.assert_allclose([rep["metrics"][k] for k in METRICS], ref, rtol=1e-6, atol=1e-6)
    assert rep["median_ratio"]["median"] == pytest.approx(med, rel=1e-6)
    assert rep["median_ratio"]["std"] == pytest.approx(std, rel=1e-4, abs=1e-7)
    assert rep["n_images"] == N and rep["split"] == "eigen"
    assert (rep["crop"], rep["mask"]) == (("garg", "garg") if camera == "rectified" else (None, "positive"))
    assert rep["min_depth"] == 1e-3 and rep["max_depth"] == 80 and rep["median_scaling"] is True
    assert rep["ground_truth"] == {**rep["ground_truth"], "source": "velodyne", "camera": camera, "value": "depth",
                                   "from_cache": False}
    assert rep["evaluated"] == {"predictions": str(root / "disp.npy")}
    # second run: ground truth from the cache, same numbers
    r2 = _eval("--data", root, "--predictions", root / "disp.npy", "--kind", "disparity", "--camera", camera,
               "--median-scaling", "--cache-dir", tmp_path / "cache", "--json", *extra)
    rep2 = json.loads(r2.stdout)
    assert rep2["ground_truth"]["from_cache"] is True and rep2["metrics"] == rep["metrics"]


def test_metric_depth_npz_and_outputs(kitti, tmp_path):
    root, lines, disp = kitti
    depth = (1.0 / disp).astype(np.float32)
    np.savez(tmp_path / "pred.npz", depth=depth, files=np.array(lines))
    ref = md2.evaluate(md2.export_gt_depths(lines, str(root)), disp, "eigen", median_scaling=False)
    r = _eval("--data", root, "--predictions", tmp_path / "pred.npz", "--no-cache",
              "--report", tmp_path / "rep.json", "--per-image", tmp_path / "per.csv", "--plot", tmp_path / "p.png")
    assert r.exit_code == 0, r.stderr
    assert "Abs Rel" in r.stdout and "RMSE" in r.stdout  # the rich table
    rep = json.loads((tmp_path / "rep.json").read_text())
    # depth resized (instead of disparity, then inverted): close to, not equal to, the disparity path
    np.testing.assert_allclose([rep["metrics"][k] for k in METRICS], ref, rtol=0.05)
    rows = list(csv.DictReader((tmp_path / "per.csv").open()))
    assert [r["line"] for r in rows] == lines
    assert np.mean([float(r["abs_rel"]) for r in rows]) == pytest.approx(rep["metrics"]["abs_rel"], rel=1e-6)
    png = cv2.imread(str(tmp_path / "p.png"))
    assert png is not None and png.shape[1] > 600


def _write_improved(root, lines):
    """KITTI's annotated depth (<drive>_sync/proj_depth/groundtruth/image_02/<frame>.png, uint16 metres × 256),
    here the Monodepth2 LiDAR map of every line (its street reaches 100 m: values at and beyond 80 m),
    and splits/eigen_benchmark/test_files.txt with Monodepth2's unpadded frame numbers."""
    gts = md2.export_gt_depths(lines, str(root))
    for ln, gt in zip(lines, gts, strict=True):
        folder, frame, _ = ln.split()
        p = root / folder / "proj_depth" / "groundtruth" / "image_02" / f"{frame}.png"
        p.parent.mkdir(parents=True, exist_ok=True)
        cv2.imwrite(str(p), np.round(gt * 256).astype(np.uint16))
    bench = [f"{ln.split()[0]} {int(ln.split()[1])} l" for ln in lines]
    (root / "splits" / "eigen_benchmark").mkdir(parents=True, exist_ok=True)
    (root / "splits" / "eigen_benchmark" / "test_files.txt").write_text("\n".join(bench) + "\n")
    return bench, gts


@pytest.mark.parametrize("median", [True, False])
def test_eigen_benchmark_equals_monodepth2_improved_ground_truth(kitti, tmp_path, median):
    root, lines, disp = kitti
    bench, gts = _write_improved(root, lines)
    assert max(float(g.max()) for g in gts) > 90  # ground truth beyond 80 m, which Monodepth2 keeps here
    # Monodepth2: export_gt_depth.py --split eigen_benchmark, then evaluate_depth.py --eval_split eigen_benchmark
    ref = md2.evaluate(md2.export_gt_depths_benchmark(bench, str(root)), disp, "eigen_benchmark",
                       median_scaling=median)
    args = ("--data", root, "--split", "eigen_benchmark", "--predictions", root / "disp.npy", "--kind", "disparity",
            "--no-cache", "--json", *(("--median-scaling",) if median else ()))
    r = _eval(*args)
    assert r.exit_code == 0, r.stderr
    rep = json.loads(r.stdout)
    # the improved ground truth by default for this split, every gt > 0, no crop
    assert rep["ground_truth"]["source"] == "improved" and rep["ground_truth"]["pixel_rounding"] == "png"
    assert (rep["mask"], rep["crop"], rep["split"]) == ("positive", None, "eigen_benchmark")
    np.testing.assert_allclose([rep["metrics"][k] for k in METRICS], ref, rtol=1e-6, atol=1e-6)
    # the eigen protocol on the same maps (Garg's crop, under 80 m) is another number, asked for by name
    garg = json.loads(_eval(*args, "--mask", "garg").stdout)
    ref_garg = md2.evaluate(md2.export_gt_depths_benchmark(bench, str(root)), disp, "eigen", median_scaling=median)
    np.testing.assert_allclose([garg["metrics"][k] for k in METRICS], ref_garg, rtol=1e-6, atol=1e-6)
    assert garg["crop"] == "garg" and abs(garg["metrics"]["rmse"] - rep["metrics"]["rmse"]) > 1e-3
    # predictions named by the eigen split's padded lines are the benchmark's unpadded ones, in that order
    np.savez(tmp_path / "named.npz", disparity=disp, files=np.array(lines))
    named = json.loads(_eval(*args[:5], tmp_path / "named.npz", *args[6:]).stdout)
    assert named["metrics"] == rep["metrics"]
    # LiDAR on that split only when asked for, and then with the eigen protocol
    velo = json.loads(_eval(*args, "--gt", "velodyne").stdout)
    assert velo["ground_truth"]["source"] == "velodyne" and velo["mask"] == "garg"


def test_eigen_benchmark_line_without_its_png_is_one_line(kitti, tmp_path):
    root, lines, _ = kitti
    bench, _ = _write_improved(root, lines)
    png = root / lines[1].split()[0] / "proj_depth" / "groundtruth" / "image_02" / f"{lines[1].split()[1]}.png"
    png.unlink()
    try:
        r = _eval("--data", root, "--split", "eigen_benchmark", "--predictions", root / "disp.npy", "--no-cache")
        _one_error_line(r, "eigen_benchmark/test_files.txt: 1 split line(s) have no improved ground truth",
                        repr(lines[1]), "not in the dataset")
    finally:
        _write_improved(root, lines)


def test_garg_crop_is_not_keyed_on_the_split_folder_name(kitti, tmp_path):
    root, lines, disp = kitti
    (tmp_path / "mine").mkdir()
    (tmp_path / "mine" / "test_files.txt").write_text("\n".join(lines) + "\n")
    args = ("--data", root, "--predictions", root / "disp.npy", "--kind", "disparity", "--no-cache", "--json")
    named = json.loads(_eval(*args).stdout)
    other = json.loads(_eval(*args, "--split-file", tmp_path / "mine" / "test_files.txt").stdout)
    assert other["split"] == "mine" and other["crop"] == "garg" and other["metrics"] == named["metrics"]


def test_benchmark_test_lines_are_refused_with_the_reason(kitti, tmp_path):
    root, _, _ = kitti
    (tmp_path / "benchmark").mkdir()
    (tmp_path / "benchmark" / "test_files.txt").write_text("image 0\nimage 1\n")
    split = tmp_path / "benchmark" / "test_files.txt"
    r = _eval("--data", root, "--predictions", root / "disp.npy", "--split-file", split)
    _one_error_line(r, "test_files.txt: line 1: 'image 0' names an image of KITTI's depth-prediction test set",
                    "no public ground truth")


@pytest.mark.slow  # builds a checkpoint and a dataset (~1.5 s)
def test_checkpoint_eval_and_scale_ambiguity_note(tmp_path):
    lines, _ = _layout(tmp_path / "d", images=True, n=2)
    cam = create("rectilinear", width=1242, height=375, fx=721.5377, fy=721.5377, cx=609.5593, cy=172.854)
    ck = make_checkpoint(tmp_path / "rect.pt", cam, size=(128, 64), scale_aware=False)
    r = _eval("--data", tmp_path / "d", "--checkpoint", ck, "--no-cache", "--json")
    assert r.exit_code == 0, r.stderr
    rep = json.loads(r.stdout)
    assert rep["ground_truth"]["camera"] == "rectified"  # from the checkpoint's camera
    assert rep["evaluated"]["checkpoint"] == str(ck) and rep["scale_aware"] is False
    assert "scale-ambiguous" in r.stderr
    assert all(np.isfinite(rep["metrics"][k]) for k in METRICS)
    r = _eval("--data", tmp_path / "d", "--checkpoint", ck, "--no-cache", "--median-scaling")
    assert r.exit_code == 0 and "scale-ambiguous" in r.stdout


def _one_error_line(r, *needles):
    assert r.exit_code == 2, (r.stdout, r.stderr)
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("error:"), r.stderr
    for n in needles:
        assert n in lines[0], lines[0]
    assert "Traceback" not in r.stderr


def test_missing_scan_of_a_split_line(tmp_path):
    lines, _ = _layout(tmp_path, n=3)
    folder, frame, _ = lines[1].split()
    (tmp_path / folder / "velodyne_points" / "data" / f"{frame}.bin").unlink()
    r = _eval("--data", tmp_path, "--predictions", tmp_path / "disp.npy", "--no-cache",
              "--report", tmp_path / "rep.json")
    _one_error_line(r, "test_files.txt", "1 split line(s) have no velodyne scan", lines[1])
    assert not (tmp_path / "rep.json").exists()


@pytest.mark.parametrize("case", ["count", "shape", "nan", "files", "not_npy"])
def test_bad_predictions(kitti, tmp_path, case):
    root, lines, disp = kitti
    p = tmp_path / "pred.npy"
    if case == "count":
        np.save(p, disp[:2])
        need = ["holds 2 predictions", "3 frames"]
    elif case == "shape":
        np.save(p, disp[0])
        need = ["N×H×W", "(192, 640)"]
    elif case == "nan":
        bad = disp.copy()
        bad[2, 5, 5] = np.nan
        np.save(p, bad)
        need = ["prediction 2", "non-finite"]
    elif case == "files":
        p = tmp_path / "pred.npz"
        np.savez(p, disparity=disp, files=np.array(lines[::-1]))
        need = ["not in split order"]
    else:
        p.write_bytes(b"not numpy")
        need = ["cannot read predictions"]
    r = _eval("--data", root, "--predictions", p, "--kind", "disparity", "--no-cache", "--report",
              tmp_path / "rep.json")
    _one_error_line(r, p.name, *need)
    assert not (tmp_path / "rep.json").exists()


def test_unreadable_calibration(tmp_path):
    _layout(tmp_path, n=2)
    (tmp_path / K.DATE / "calib_cam_to_cam.txt").write_bytes(b"\x00\x01garbage")
    r = _eval("--data", tmp_path, "--predictions", tmp_path / "disp.npy", "--no-cache")
    _one_error_line(r, "calib_cam_to_cam.txt")


def test_raw_garg_crop_without_a_rectified_camera_is_one_line(tmp_path):
    _layout(tmp_path, n=2)
    c2c = tmp_path / K.DATE / "calib_cam_to_cam.txt"
    c2c.write_text("".join(ln + "\n" for ln in c2c.read_text().splitlines() if not ln.startswith("P_rect_02")))
    args = ("--data", tmp_path, "--predictions", tmp_path / "disp.npy", "--kind", "disparity", "--camera", "raw",
            "--no-cache")
    r = _eval(*args)
    _one_error_line(r, "calib_cam_to_cam.txt: no rectified camera (P_rect_XX, R_rect_00, S_rect_XX) to define "
                       "Garg's crop of a raw camera in")
    r = _eval(*args, "--gt", "improved")
    _one_error_line(r, "calib_cam_to_cam.txt: no rectified camera", "the improved ground truth")
    assert _eval(*args, "--mask", "range").exit_code == 0  # the LiDAR itself needs no rectified camera


@pytest.mark.parametrize("args,need", [
    (["--mask", "crop"], "--mask must be one of garg, positive, range"),
    ([], "exactly one of"),
    (["--checkpoint", "x.pt"], "exactly one of"),
    (["--camera", "fisheye"], "--camera"),
    (["--min-depth", "90"], "min-depth"),
])
def test_bad_options(kitti, args, need):
    root, _, _ = kitti
    pred = [] if args == [] else ["--predictions", str(root / "disp.npy")]
    r = _eval("--data", root, *pred, *args, "--no-cache")
    _one_error_line(r, need)


def test_missing_split_file(tmp_path):
    r = _eval("--data", tmp_path, "--predictions", tmp_path / "p.npy", "--split", "nosuch")
    _one_error_line(r, "split file not found", "nosuch")


def test_distance_output_is_converted_to_depth_by_ray_z():
    from urdn_cli.evaluate.pipeline import convert_output, ray_z

    cam = create("rectilinear", width=3, height=3, fx=1.0, fy=1.0, cx=1.0, cy=1.0)
    rz = ray_z(cam)
    # pixel (0, 0) is the direction (−1, −1, 1): z of the unit ray = 1/√3; the centre pixel looks straight on
    assert rz[1, 1] == pytest.approx(1.0) and rz[0, 0] == pytest.approx(1 / np.sqrt(3))
    dist = np.full((1, 3, 3), 6.0, np.float32)
    depth = convert_output(dist, "distance", "depth", rz)
    assert depth[0, 0, 0] == pytest.approx(6 / np.sqrt(3)) and depth[0, 1, 1] == pytest.approx(6.0)
    np.testing.assert_allclose(convert_output(depth, "depth", "distance", rz), dist, rtol=1e-6)


@pytest.mark.slow  # builds a checkpoint and a dataset (~1.5 s)
def test_checkpoint_raw_camera_distance_output(tmp_path):
    lines, _ = _layout(tmp_path / "d", images=True, n=2)
    from urdn_cli.calib import read_camera

    cam = read_camera(tmp_path / "d" / K.DATE / "calib_cam_to_cam.txt", camera="02")
    ck = make_checkpoint(tmp_path / "raw.pt", cam, size=(128, 64), output="distance")
    r = _eval("--data", tmp_path / "d", "--checkpoint", ck, "--no-cache", "--json", "--batch", "1")
    assert r.exit_code == 0, r.stderr
    rep = json.loads(r.stdout)
    assert rep["ground_truth"]["camera"] == "raw" and rep["ground_truth"]["value"] == "depth"
    assert rep["evaluated"]["output"] == "distance" and rep["evaluated"]["camera_model"] == "brown_conrady"
    assert rep["scale_aware"] is True and rep["n_images"] == 2


def test_defaults_from_urdn_toml(kitti, tmp_path, monkeypatch):
    root, lines, disp = kitti
    (tmp_path / "urdn.toml").write_text(f'[workspace]\ndata = "{root}"\n\n[eval]\ncamera = "raw"\nmax_depth = 50.0\n'
                                        'rounding = "centre"\n')
    monkeypatch.chdir(tmp_path)
    r = _eval("--predictions", root / "disp.npy", "--kind", "disparity", "--no-cache", "--json")
    assert r.exit_code == 0, r.stderr
    rep = json.loads(r.stdout)
    assert rep["data"] == str(root) and rep["ground_truth"]["camera"] == "raw" and rep["max_depth"] == 50.0
    assert rep["ground_truth"]["pixel_rounding"] == "centre"
    r = _eval("--predictions", root / "disp.npy", "--kind", "disparity", "--no-cache", "--json",
              "--camera", "rectified", "--max-depth", "80")  # flags win
    rep = json.loads(r.stdout)
    assert rep["ground_truth"]["camera"] == "rectified" and rep["max_depth"] == 80.0
