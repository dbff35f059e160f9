"""KITTI's improved ground truth lifted into a raw camera, Garg's crop of a raw camera through its rays,
and the masks: hand-placed points and OpenCV (``cv2.projectPoints``, ``cv2.undistortPointsIter``) as
the independent references."""

import cv2
import numpy as np
import pytest

from urdn_cli.calib import kitti as CK
from urdn_cli.calib.kitti import read_kitti_calib, velo_to_cam
from urdn_cli.data.layouts.kitti_raw import kitti_camera
from urdn_cli.evaluate import groundtruth as G
from urdn_cli.evaluate import kitti_protocol as KP
from urdn_cli.evaluate.protocol import Protocol, crop_bounds, evaluate_image

from . import kitti_fixture as K


def _date(tmp_path, c2c=K.CAM_TO_CAM, v2c=K.VELO_TO_CAM):
    (tmp_path / "calib_cam_to_cam.txt").write_text(c2c)
    (tmp_path / "calib_velo_to_cam.txt").write_text(v2c)
    cam2cam = read_kitti_calib(tmp_path / "calib_cam_to_cam.txt")
    v2c_m = velo_to_cam(tmp_path / "calib_velo_to_cam.txt")
    return (cam2cam, v2c_m, CK.kitti_raw_extrinsic(cam2cam, v2c_m, "02"), kitti_camera(tmp_path, "02", raw=True),
            cam2cam["P_rect_02"].reshape(3, 4), cam2cam["R_rect_00"].reshape(3, 3))


def _one_pixel(shape, r, c, z):
    return G.SparseDepth(shape, np.array([r * shape[1] + c], np.int64), np.array([z], np.float32))


@pytest.mark.parametrize("rounding", ["centre", "kitti"])
def test_ideal_rig_lifts_a_pixel_onto_the_same_pixel(tmp_path, rounding):
    # zero distortion, identity rectification, raw K = rectified K, camera 02 = camera 00 + t02 and
    # P_rect_02 = K·[I | t02]: the raw and rectified cameras are one camera, so every pixel maps to itself
    _, v2c, ext, cam, p, r_rect = _date(tmp_path, *K.ideal_calibration(t02=(0.06, 0.0, 0.0)))
    off = G.ROUNDING[rounding]
    gt = _one_pixel((375, 1242), 200, 700, 12.5)
    pts = KP.lift_rectified(gt, p, off)
    # by hand: X_r = K⁻¹·z·(u, v, 1) − t02 with (u, v) = (700, 200) − offset
    u, v = 700 - off, 200 - off
    want = np.array([(u - 609.5593) * 12.5 / 721.5377 - 0.06, (v - 172.854) * 12.5 / 721.5377, 12.5])
    np.testing.assert_allclose(pts[0], want, atol=1e-5)
    raw = KP.improved_raw_gt(gt, p, r_rect, v2c, ext, cam, "depth", off)
    assert raw.shape == (375, 1242) and raw.index.tolist() == gt.index.tolist()
    assert raw.value[0] == pytest.approx(12.5, abs=1e-5)


def test_real_calibration_lift_equals_opencv_projection(tmp_path):
    cam2cam, v2c, ext, cam, p, r_rect = _date(tmp_path)
    rng = np.random.default_rng(4)
    shape = CK.rect_image_shape(cam2cam, "02")
    rows, cols = rng.integers(150, 370, 300), rng.integers(5, 1237, 300)
    flat = np.unique(rows * shape[1] + cols)
    z = rng.uniform(3, 85, flat.size).astype(np.float32)
    gt = G.SparseDepth(shape, flat, z)
    pts = KP.lift_rectified(gt, p, 0)
    # the lifted point is on its pixel's ray of the rectified camera, at its depth
    h = np.c_[pts, np.ones(len(pts))] @ p.T
    np.testing.assert_allclose(h[:, 2], z, rtol=1e-7)
    np.testing.assert_allclose(h[:, 0] / h[:, 2], gt.cols, atol=1e-7)
    np.testing.assert_allclose(h[:, 1] / h[:, 2], gt.rows, atol=1e-7)
    # its raw pixel and depth: camera 02 = [R_02 | T_02] · R_rect_00ᵀ · X_r, OpenCV's Brown-Conrady
    x00 = pts @ r_rect  # R_rect_00ᵀ · X_r, row-wise
    x02 = x00 @ cam2cam["R_02"].reshape(3, 3).T + cam2cam["T_02"]
    uv, _ = cv2.projectPoints(x02.reshape(-1, 1, 3), np.zeros(3), np.zeros(3), cam2cam["K_02"].reshape(3, 3),
                              cam2cam["D_02"])
    uv = uv.reshape(-1, 2)
    raw = KP.improved_raw_gt(gt, p, r_rect, v2c, ext, cam, "depth", 0)
    want = {}
    for (u, v), d in zip(np.round(uv).astype(int), x02[:, 2], strict=True):
        if 0 <= u < cam.width and 0 <= v < cam.height:
            k = v * cam.width + u
            want[k] = min(want.get(k, np.inf), d)
    assert raw.index.tolist() == sorted(want)
    np.testing.assert_allclose(raw.value, [want[k] for k in sorted(want)], rtol=1e-6)
    # distance for a wide lens: the same points, their range
    dist = KP.improved_raw_gt(gt, p, r_rect, v2c, ext, cam, "distance", 0)
    assert (dist.value >= raw.value).all() and dist.index.tolist() == raw.index.tolist()


@pytest.mark.slow  # every pixel of the 1392×512 raw frame through both solvers (~2 s)
def test_garg_crop_of_the_raw_camera_equals_opencv_undistortion(tmp_path):
    cam2cam, v2c, ext, cam, p, r_rect = _date(tmp_path)
    rect_shape = CK.rect_image_shape(cam2cam, "02")
    rot = KP.rect_from_raw(ext, v2c, r_rect)
    np.testing.assert_allclose(rot, r_rect @ cam2cam["R_02"].reshape(3, 3).T, atol=1e-12)
    win = KP.garg_ray_window(cam, rot, p, rect_shape, 0)
    assert win.shape == (512, 1392)
    # OpenCV: each raw pixel undistorted, rotated by R and projected by P_rect's K (its rectified pixel)
    u, v = np.meshgrid(np.arange(1392.0), np.arange(512.0))
    pts = np.stack([u, v], -1).reshape(-1, 1, 2)
    crit = (cv2.TERM_CRITERIA_COUNT | cv2.TERM_CRITERIA_EPS, 100, 1e-12)
    rect = cv2.undistortPoints(pts, cam2cam["K_02"].reshape(3, 3), cam2cam["D_02"], R=rot, P=p[:, :3], criteria=crit)
    rect = rect.reshape(512, 1392, 2)
    r0, r1, c0, c1 = crop_bounds(rect_shape)
    cr, rr = np.round(rect[..., 0]), np.round(rect[..., 1])
    want = (rr >= r0) & (rr < r1) & (cr >= c0) & (cr < c1)
    np.testing.assert_array_equal(win, want)  # every pixel
    # the middle of the raw frame, rows 194–481 and columns 74–1341, not Garg's fractions of the raw
    # frame (rows 208–506, columns 50–1340)
    rows, cols = np.nonzero(win)
    assert (rows.min(), rows.max(), cols.min(), cols.max()) == (194, 481, 74, 1341)
    assert crop_bounds((512, 1392)) == (208, 507, 50, 1341)  # row0, row1, col0, col1 (exclusive ends)
    assert 0.3 < win.mean() < 0.6


def test_masks_by_hand():
    gt = G.SparseDepth((4, 6), np.array([1, 8, 15, 22]), np.array([0.0005, 5.0, 85.0, 40.0], np.float32))
    pred = np.full((4, 6), 10.0, np.float32)
    # positive: every gt > 0 (85 m kept; the 0.5 mm one too); prediction clamped to [min, max]
    res = evaluate_image(gt, pred, Protocol(crop=None, gt_mask="positive"))
    assert res.n_pixels == 4 and res.gt.tolist() == pytest.approx([0.0005, 5.0, 85.0, 40.0])
    res = evaluate_image(gt, pred, Protocol(crop=None))  # range: min < gt < max
    assert res.gt.tolist() == pytest.approx([5.0, 40.0])
    window = np.zeros((4, 6), bool)
    window[1, 2] = window[3, 4] = True  # flat 8 and 22
    res = evaluate_image(gt, pred, Protocol(crop="garg_rays", gt_mask="positive"), window)
    assert res.index.tolist() == [8, 22]
    with pytest.raises(ValueError, match="needs a window"):
        evaluate_image(gt, pred, Protocol(crop="garg_rays"))
    assert KP.default_mask("kitti", "improved", False) == "positive"
    assert KP.default_mask("kitti", "velodyne", False) == "garg"
    assert KP.default_mask("kitti", "velodyne", True) == "range"
    assert KP.default_mask("woodscape", "velodyne", True) == "range"
