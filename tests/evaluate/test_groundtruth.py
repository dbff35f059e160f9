"""LiDAR -> depth map: hand-placed points, raw == rectified for an ideal rig, Monodepth2 equality."""

import numpy as np
import pytest

from urdn_cli.calib import kitti as CK
from urdn_cli.calib import read_camera
from urdn_cli.calib.kitti import read_kitti_calib, velo_to_cam
from urdn_cli.cameras import create
from urdn_cli.errors import UserError
from urdn_cli.evaluate import groundtruth as G

from . import kitti_fixture as K
from . import monodepth2_reference as md2


def _calib(tmp_path, c2c=K.CAM_TO_CAM, v2c=K.VELO_TO_CAM):
    (tmp_path / "calib_cam_to_cam.txt").write_text(c2c)
    (tmp_path / "calib_velo_to_cam.txt").write_text(v2c)
    cam2cam = read_kitti_calib(tmp_path / "calib_cam_to_cam.txt")
    return cam2cam, velo_to_cam(tmp_path / "calib_velo_to_cam.txt")


def test_hand_placed_point_lands_on_hand_derived_pixel(tmp_path):
    cam2cam, cam_from_velo = _calib(tmp_path, *K.ideal_calibration(t02=(0.06, 0.0, 0.0)))
    p = CK.kitti_rect_projection(cam2cam, cam_from_velo, "02")
    # LiDAR point (x forward 10, y left 1, z up −0.5) -> camera (−1, 0.5, 10).
    # P_rect_02 = K·[I | (0.06, 0, 0)]: u = (721.5377·(−1 + 0.06) + 609.5593·10) / 10 = 541.73386,
    # v = (721.5377·0.5 + 172.854·10) / 10 = 208.89089. KITTI rounding: round(u) − 1 = 541,
    # round(v) − 1 = 208. Depth = LiDAR forward x = 10.
    velo = np.array([[10.0, 1.0, -0.5, 0.3], [-5.0, 0.0, 0.0, 1.0]], np.float32)  # 2nd is behind: dropped
    m = G.rectified_gt(velo, p, CK.rect_image_shape(cam2cam, "02"))
    assert m.shape == (375, 1242)
    assert m.index.tolist() == [208 * 1242 + 541]
    assert m.value.tolist() == [10.0]
    dense = m.dense()
    assert dense[208, 541] == 10.0 and np.count_nonzero(dense) == 1


def test_hand_placed_point_real_calibration(tmp_path):
    cam2cam, cam_from_velo = _calib(tmp_path)
    # A point straight ahead of camera 02 at 20 m, built by inverting the real chain by hand:
    # X_rect = (x, y, 20) with P_rect_02 · (X_rect, 1) landing on pixel centre (700.3, 180.2) (1-based).
    P = cam2cam["P_rect_02"].reshape(3, 4)
    z = 20.0
    u, v = 700.3, 180.2
    # u·(z + P[2,3]) = P[0,0]·x + P[0,2]·z + P[0,3]  ->  x
    x = (u * (z + P[2, 3]) - P[0, 2] * z - P[0, 3]) / P[0, 0]
    y = (v * (z + P[2, 3]) - P[1, 2] * z - P[1, 3]) / P[1, 1]
    r_rect = cam2cam["R_rect_00"].reshape(3, 3)
    x_cam00 = r_rect.T @ np.array([x, y, z])
    x_velo = np.linalg.inv(cam_from_velo) @ np.r_[x_cam00, 1.0]
    m = G.rectified_gt(x_velo[None].astype(np.float64), CK.kitti_rect_projection(cam2cam, cam_from_velo),
                       (375, 1242))
    assert m.index.tolist() == [(180 - 1) * 1242 + (700 - 1)]
    assert m.value[0] == pytest.approx(x_velo[0], abs=1e-5)


def test_nearest_point_kept_per_pixel():
    flat = np.array([5, 3, 5, 5, 3, 9])
    val = np.array([4.0, 2.0, 1.5, 7.0, 9.0, 3.0])
    m = G.nearest_per_pixel(flat, val, (2, 5))
    assert m.index.tolist() == [3, 5, 9] and m.value.tolist() == [2.0, 1.5, 3.0]


def test_raw_equals_rectified_for_ideal_rig(tmp_path):
    cam2cam, cam_from_velo = _calib(tmp_path, *K.ideal_calibration(t02=(0.06, 0.0, 0.0)))
    velo = K.street_scan(np.random.default_rng(3), beams=40, azimuths=800)
    rect = G.rectified_gt(velo, CK.kitti_rect_projection(cam2cam, cam_from_velo), CK.rect_image_shape(cam2cam))
    cam = read_camera(tmp_path / "calib_cam_to_cam.txt", camera="02")
    assert cam.model == "brown_conrady" and all(cam.params[k] == 0 for k in ("k1", "k2", "p1", "p2", "k3"))
    raw = G.raw_gt(velo, CK.kitti_raw_extrinsic(cam2cam, cam_from_velo), cam, "depth")
    assert rect.index.size > 1000
    np.testing.assert_array_equal(raw.index, rect.index)
    np.testing.assert_allclose(raw.value, rect.value, rtol=0, atol=1e-6)


def test_rectified_equals_monodepth2_generate_depth_map(tmp_path):
    """Real 2011_09_26 calibration, a 120k-point scan: identical maps except Monodepth2's sub2ind
    quirk, which can only touch the first and last columns."""
    _calib(tmp_path)
    velo = K.street_scan(np.random.default_rng(1))
    velo.tofile(tmp_path / "scan.bin")
    ref = md2.generate_depth_map(str(tmp_path), str(tmp_path / "scan.bin"), 2, True).astype(np.float32)
    cam2cam = read_kitti_calib(tmp_path / "calib_cam_to_cam.txt")
    ours = G.rectified_gt(G.load_velodyne(tmp_path / "scan.bin"),
                          CK.kitti_rect_projection(cam2cam, velo_to_cam(tmp_path / "calib_velo_to_cam.txt")),
                          CK.rect_image_shape(cam2cam)).dense()
    assert ours.shape == ref.shape == (375, 1242)
    assert np.count_nonzero(ref) > 10000
    np.testing.assert_array_equal(ours[:, 1:-1], ref[:, 1:-1])
    # the edge columns: every urdn value is a real nearest point, never larger than Monodepth2's
    assert (np.count_nonzero(ours[:, [0, -1]] != ref[:, [0, -1]])) <= 0.01 * ref.shape[0] * 2


def test_raw_equals_opencv_projectpoints_loop(tmp_path):
    """Raw camera 02 (brown_conrady K_02/D_02 at 1392×512) against the same loop through cv2.projectPoints."""
    cam2cam, cam_from_velo = _calib(tmp_path)
    velo = K.street_scan(np.random.default_rng(2))
    velo.tofile(tmp_path / "scan.bin")
    ref = md2.generate_depth_map_raw(str(tmp_path), str(tmp_path / "scan.bin"), 2).astype(np.float32)
    cam = read_camera(tmp_path / "calib_cam_to_cam.txt", camera="02")
    assert (cam.width, cam.height) == (1392, 512)
    ours = G.raw_gt(velo, CK.kitti_raw_extrinsic(cam2cam, cam_from_velo), cam, "depth").dense()
    assert np.count_nonzero(ref) > 10000
    np.testing.assert_allclose(ours[:, 1:-1], ref[:, 1:-1], rtol=0, atol=1e-5)
    assert np.count_nonzero(ours[:, 1:-1]) == np.count_nonzero(ref[:, 1:-1])


def test_fisheye_gives_distance_along_the_ray():
    cam = create("kannala_brandt", width=200, height=200, fx=60.0, fy=60.0, cx=99.5, cy=99.5,
                 k1=0.0, k2=0.0, k3=0.0, k4=0.0)
    # a point 120° off-axis sideways, 5 m away: behind the image plane, inside the fisheye's view
    th = np.deg2rad(100.0)
    pt = 5.0 * np.array([np.sin(th), 0.0, np.cos(th)])
    m = G.raw_gt(pt[None], np.eye(4), cam, "distance", index_offset=0)
    # equidistant: r = f·θ = 60·1.745329 = 104.7198 px -> u = 99.5 + 104.7198 = 204.2 > 199: outside
    assert m.index.size == 0
    th = np.deg2rad(95.0)
    pt = 5.0 * np.array([np.sin(th), 0.0, np.cos(th)])
    m = G.raw_gt(pt[None], np.eye(4), cam, "distance", index_offset=0)
    u = 99.5 + 60.0 * th  # = 198.984 -> column 199, row round(99.5) = 100 (half to even)
    assert m.index.tolist() == [100 * 200 + int(np.round(u))]
    assert m.value[0] == pytest.approx(5.0, abs=1e-6)


def test_load_velodyne_rejects_truncated_file(tmp_path):
    (tmp_path / "bad.bin").write_bytes(b"\0" * 18)
    with pytest.raises(UserError, match="bad.bin"):
        G.load_velodyne(tmp_path / "bad.bin")


def test_depth_png_is_metres_times_256(tmp_path):
    import cv2

    img = np.zeros((4, 6), np.uint16)
    img[1, 2] = 256 * 10 + 128  # 10.5 m
    img[3, 5] = 65535
    cv2.imwrite(str(tmp_path / "d.png"), img)
    m = G.read_depth_png(tmp_path / "d.png")
    assert m.shape == (4, 6) and m.index.tolist() == [8, 23]
    np.testing.assert_allclose(m.value, [10.5, 65535 / 256])
