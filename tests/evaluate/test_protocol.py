"""One image's protocol (resize, mask, Garg crop, median scaling, clamp) against Monodepth2's loop."""

import numpy as np
import pytest

from urdn_cli.calib import kitti as CK
from urdn_cli.calib import read_camera
from urdn_cli.calib.kitti import read_kitti_calib, velo_to_cam
from urdn_cli.evaluate import groundtruth as G
from urdn_cli.evaluate.metrics import METRICS, mean_errors
from urdn_cli.evaluate.protocol import Protocol, crop_bounds, evaluate_image

from . import kitti_fixture as K
from . import monodepth2_reference as md2


@pytest.fixture(scope="module")
def layout(tmp_path_factory):
    root = tmp_path_factory.mktemp("kitti")
    rng = np.random.default_rng(7)
    scans = [K.street_scan(rng, beams=64, azimuths=1000) for _ in range(4)]
    lines = K.write_layout(root, scans)
    return root, lines, K.disparities_from_gt(md2.export_gt_depths(lines, str(root)), rng)


def _ours(root, lines, preds, raw, **kw):
    day = root / K.DATE
    c2c = read_kitti_calib(day / "calib_cam_to_cam.txt")
    v2c = velo_to_cam(day / "calib_velo_to_cam.txt")
    cam = read_camera(day / "calib_cam_to_cam.txt", camera="02")
    errs = []
    for line, pred in zip(lines, preds, strict=True):
        folder, frame, _ = line.split()
        velo = G.load_velodyne(root / folder / "velodyne_points" / "data" / f"{int(frame):010d}.bin")
        if raw:
            gt = G.raw_gt(velo, CK.kitti_raw_extrinsic(c2c, v2c), cam, "depth")
        else:
            gt = G.rectified_gt(velo, CK.kitti_rect_projection(c2c, v2c), CK.rect_image_shape(c2c))
        errs.append(evaluate_image(gt, pred, Protocol(kind="disparity", **kw)).errors)
    return mean_errors(errs)


@pytest.mark.parametrize("raw", [False, True], ids=["rectified", "raw"])
@pytest.mark.parametrize("median", [True, False], ids=["median", "metric"])
def test_equals_monodepth2_evaluate_depth(layout, raw, median):
    root, lines, preds = layout
    ref = md2.evaluate(md2.export_gt_depths(lines, str(root), raw=raw), preds, "eigen", median_scaling=median)
    ours = _ours(root, lines, preds, raw, median_scaling=median)
    # Monodepth2 computes in float32, urdn in float64: equal to 1e-6, absolute and relative
    np.testing.assert_allclose([ours[k] for k in METRICS], ref, rtol=0, atol=1e-6)
    np.testing.assert_allclose([ours[k] for k in METRICS], ref, rtol=1e-6, atol=0)
    assert 0.05 < ours["abs_rel"] < 0.3 and 0.5 < ours["a1"] < 1  # a realistic comparison, not a degenerate one


def test_garg_crop_bounds_for_kitti_sizes():
    # int32 truncation of 0.40810811·375 = 153.04, 0.99189189·375 = 371.96, ·1242: 44.65, 1197.35
    assert crop_bounds((375, 1242)) == (153, 371, 44, 1197)
    assert crop_bounds((512, 1392)) == (208, 507, 50, 1341)


def test_mask_crop_clamp_and_median_by_hand():
    h, w = 375, 1242
    flat = np.array([10 * w + 600, 200 * w + 600, 200 * w + 601, 300 * w + 700, 300 * w + 20, 250 * w + 900])
    gt = G.SparseDepth((h, w), flat, np.array([5.0, 10.0, 20.0, 90.0, 4.0, 40.0], np.float32))
    # kept: rows 153..370 and columns 44..1196, 1e-3 < gt < 80 -> (200,600)=10, (200,601)=20, (250,900)=40
    pred = np.full((h, w), 20.0, np.float32)
    pred[250, 900] = 100.0  # clamped to 80 (without median scaling)
    r = evaluate_image(gt, pred, Protocol())
    assert r.n_pixels == 3
    np.testing.assert_allclose(r.pred, [20.0, 20.0, 80.0])
    assert r.errors["abs_rel"] == pytest.approx((1.0 + 0.0 + 1.0) / 3)
    r = evaluate_image(gt, pred, Protocol(median_scaling=True))
    assert r.ratio == pytest.approx(20.0 / 20.0)
    pred2 = np.full((h, w), 2.0, np.float32)
    r = evaluate_image(gt, pred2, Protocol(median_scaling=True))
    assert r.ratio == pytest.approx(10.0) and r.errors["abs_rel"] == pytest.approx((1.0 + 0 + 0.5) / 3)


def test_prediction_is_resized_bilinear_to_gt_size():
    import cv2

    gt = G.SparseDepth((8, 12), np.arange(96), np.full(96, 5.0, np.float32))
    pred = np.arange(24, dtype=np.float32).reshape(4, 6) + 1
    r = evaluate_image(gt, pred, Protocol(crop=None))
    np.testing.assert_allclose(r.pred, cv2.resize(pred, (12, 8)).reshape(-1))


def test_no_valid_pixel_is_an_error():
    gt = G.SparseDepth((10, 10), np.array([0]), np.array([5.0], np.float32))  # row 0: outside the crop
    with pytest.raises(ValueError, match="no ground-truth pixel"):
        evaluate_image(gt, np.ones((10, 10), np.float32), Protocol())
