"""KITTI raw and WoodScape readers on fixtures in the real layouts with the real numbers."""

from __future__ import annotations

import numpy as np
import pytest

from urdn_cli.calib import read_camera, write_camera
from urdn_cli.calib.kitti import read_kitti_calib, velo_to_cam
from urdn_cli.errors import UserError

from .fixtures import KITTI_02, KITTI_CAM_TO_CAM, KITTI_VELO_TO_CAM, WOODSCAPE_FV, WOODSCAPE_FV_PARAMS, write


def test_read_kitti_calib_every_key(tmp_path):
    d = read_kitti_calib(write(tmp_path, "calib_cam_to_cam.txt", KITTI_CAM_TO_CAM))
    assert d["K_02"].shape == (9,) and d["P_rect_02"].shape == (12,) and d["S_02"].shape == (2,)
    assert d["K_02"][0] == 959.791 and d["P_rect_02"][3] == 44.85728
    assert d["corner_dist"][0] == 0.0995
    assert "calib_time" not in d  # not numeric: its value holds colons


def test_kitti_wrapped_lines_read_the_same(tmp_path):
    wrapped = KITTI_CAM_TO_CAM.replace(
        "K_02: 9.597910e+02 0.000000e+00 6.960217e+02 ",
        "K_02: 9.597910e+02 0.000000e+00 6.960217e+02\n    ",
    ).replace("P_rect_02: 7.215377e+02 0.000000e+00 6.095593e+02 4.485728e+01 ",
              "P_rect_02: 7.215377e+02 0.000000e+00 6.095593e+02 4.485728e+01\n")
    assert wrapped != KITTI_CAM_TO_CAM
    a = read_kitti_calib(write(tmp_path, "a.txt", KITTI_CAM_TO_CAM))
    b = read_kitti_calib(write(tmp_path, "b.txt", wrapped))
    assert a.keys() == b.keys() and all(np.array_equal(a[k], b[k]) for k in a)
    cam = read_camera(tmp_path / "b.txt")
    assert cam.params == KITTI_02


def test_velo_to_cam(tmp_path):
    T = velo_to_cam(write(tmp_path, "calib_velo_to_cam.txt", KITTI_VELO_TO_CAM))
    assert T.shape == (4, 4)
    np.testing.assert_array_equal(T[0], [7.533745e-03, -9.999714e-01, -6.166020e-04, -4.069766e-03])
    np.testing.assert_array_equal(T[3], [0, 0, 0, 1])
    # the LiDAR's forward axis (x) looks along the camera's z
    assert (T[:3, :3] @ [1, 0, 0])[2] > 0.999


def test_kitti_raw_camera_02_default(tmp_path):
    cam = read_camera(write(tmp_path, "calib_cam_to_cam.txt", KITTI_CAM_TO_CAM))
    assert cam.model == "brown_conrady" and (cam.width, cam.height) == (1392, 512)
    assert cam.params == KITTI_02
    assert cam.source["format"] == "kitti" and cam.source["camera"] == "02"
    T = np.array(cam.extrinsics["T_cam_from_ref"])
    np.testing.assert_array_equal(T[:3, 3], [5.956621e-02, 2.900141e-04, 2.577209e-03])
    np.testing.assert_allclose(np.array(cam.extrinsics["T_ref_from_cam"]) @ T, np.eye(4), atol=1e-12)
    assert cam.extrinsics["reference"] == "camera_00"
    # hand check: the principal point projects the optical axis; a point 1 m right at 10 m is
    # x = 0.1, r² = 0.01, radial = 1 − 0.3691481e-2 + 0.1968681e-4 − 0.06770705e-6
    uv, ok = cam.project(np.array([[0.0, 0.0, 1.0], [1.0, 0.0, 10.0]]))
    assert ok.all()
    rad = 1 - 0.3691481 * 0.01 + 0.1968681 * 1e-4 - 0.06770705 * 1e-6
    xd = 0.1 * rad + 0.0005677587 * (0.01 + 2 * 0.01)
    yd = 0.001353473 * 0.01
    np.testing.assert_allclose(uv[1], [696.0217 + 959.791 * xd, 224.1806 + 956.9251 * yd], atol=1e-9)


def test_kitti_camera_03_and_rectified(tmp_path):
    p = write(tmp_path, "calib_cam_to_cam.txt", KITTI_CAM_TO_CAM)
    c3 = read_camera(p, camera="03")
    assert c3.params["fx"] == 903.7596 and c3.params["k3"] == -0.0538246
    r2 = read_camera(p, camera="02", rectified=True)
    assert r2.model == "rectilinear" and (r2.width, r2.height) == (1242, 375)
    assert r2.params == {"fx": 721.5377, "fy": 721.5377, "cx": 609.5593, "cy": 172.854}
    # rectified camera 02 sits ~6 cm to the left of camera 00: t = K⁻¹·P[:, 3]
    t = np.array(r2.extrinsics["T_cam_from_ref"])[:3, 3]
    assert t[2] == pytest.approx(2.745884e-03)
    assert t[0] == pytest.approx((44.85728 - 609.5593 * 2.745884e-03) / 721.5377, rel=1e-12)


def test_kitti_missing_camera_names_the_ones_present(tmp_path):
    p = write(tmp_path, "calib_cam_to_cam.txt", KITTI_CAM_TO_CAM)
    with pytest.raises(UserError, match=r"no camera '01' \(the file has 00, 02, 03\)"):
        read_camera(p, camera="01")


def test_kitti_bad_values(tmp_path):
    bad = KITTI_CAM_TO_CAM.replace("D_02: -3.691481e-01 ", "D_02: ")
    with pytest.raises(UserError, match="D_02: expected 5 values, got 4"):
        read_camera(write(tmp_path, "c.txt", bad))
    nan = KITTI_CAM_TO_CAM.replace("K_02: 9.597910e+02", "K_02: nan")
    with pytest.raises(UserError, match="K_02: value 1 is nan"):
        read_camera(write(tmp_path, "d.txt", nan))
    missing = "\n".join(ln for ln in KITTI_CAM_TO_CAM.splitlines() if not ln.startswith("S_02"))
    with pytest.raises(UserError, match="missing key 'S_02'"):
        read_camera(write(tmp_path, "e.txt", missing))


def test_velo_file_is_not_a_camera(tmp_path):
    with pytest.raises(UserError, match="calib_velo_to_cam"):
        read_camera(write(tmp_path, "calib_velo_to_cam.txt", KITTI_VELO_TO_CAM), fmt="kitti")


def test_woodscape_fv(tmp_path):
    cam = read_camera(write(tmp_path, "00000_FV.json", WOODSCAPE_FV))
    assert cam.model == "polynomial" and (cam.width, cam.height) == (1280, 966) and cam.name == "FV"
    for k, v in WOODSCAPE_FV_PARAMS.items():
        assert cam.params[k] == pytest.approx(v, abs=1e-12), k
    T = np.array(cam.extrinsics["T_ref_from_cam"])
    assert cam.extrinsics["reference"] == "vehicle"
    np.testing.assert_array_equal(T[:3, 3], [3.7484, 0.0, 0.6601699999999999])
    # a front camera: its optical axis points forward (+x, ISO 8855) and down (−z) in the vehicle
    axis = T[:3, :3] @ [0, 0, 1]
    assert axis[0] > 0.9 and axis[2] < -0.3
    # image x (right) points to the vehicle's right (−y)
    assert (T[:3, :3] @ [1, 0, 0])[1] < -0.99
    # hand check: θ = 0.5 rad at azimuth 0 lands at u = cx + ρ(0.5)
    rho = 339.749 * 0.5 - 31.988 * 0.25 + 48.275 * 0.125 - 7.201 * 0.0625
    uv, ok = cam.project(np.array([np.sin(0.5), 0.0, np.cos(0.5)]))
    assert ok and uv[0] == pytest.approx(643.442 + rho, abs=1e-9) and uv[1] == pytest.approx(479.407, abs=1e-9)
    # WoodScape's "190°" lens: the horizontal field of view through the principal point
    assert 185 < cam.fov_deg()["horizontal"] < 195


def test_woodscape_round_trip(tmp_path):
    cam = read_camera(write(tmp_path, "fv.json", WOODSCAPE_FV))
    out = write_camera(cam, tmp_path / "out.json")
    back = read_camera(out)
    assert back.model == "polynomial"
    uv = cam.pixel_grid()[::37, ::41].reshape(-1, 2)
    r1, _ = cam.unproject(uv)
    np.testing.assert_allclose(back.project(r1)[0], cam.project(r1)[0], atol=1e-9)
    np.testing.assert_allclose(back.extrinsics["T_ref_from_cam"], cam.extrinsics["T_ref_from_cam"], atol=1e-12)


def test_woodscape_bad(tmp_path):
    with pytest.raises(UserError, match="missing key 'k3' in intrinsic"):
        read_camera(write(tmp_path, "a.json", WOODSCAPE_FV.replace('"k3": 48.275,', "")))
    with pytest.raises(UserError, match="extrinsic.quaternion: expected 4 values, got 3"):
        read_camera(write(tmp_path, "b.json", WOODSCAPE_FV.replace("0.5941767906169857,", "")))
    with pytest.raises(UserError, match="not supported"):
        read_camera(write(tmp_path, "c.json", WOODSCAPE_FV.replace('"radial_poly"', '"mei"')))


def test_one_quaternion_conversion_matches_scipy_and_the_synthetic_presets_use_it():
    """calib._values' quaternion <-> matrix (x, y, z, w, scalar last) agrees with scipy's Rotation on
    random rotations (including ones near 180°, where Shepperd's branches switch), with w >= 0; the
    synthetic presets (WoodScape's mount) go through the same functions."""
    from scipy.spatial.transform import Rotation

    from urdn_cli.calib import _values as V
    from urdn_cli.data.synthetic import presets as P

    rots = Rotation.random(200, random_state=3)
    axes = np.random.default_rng(1).normal(size=(50, 3))
    near_pi = Rotation.from_rotvec(axes / np.linalg.norm(axes, axis=1, keepdims=True) * (np.pi - 1e-3))
    for r in list(rots) + list(near_pi) + [Rotation.from_rotvec([0, np.pi, 0])]:
        R = r.as_matrix()
        q = V.matrix_to_quat(R)
        ref = r.as_quat()
        ref = ref if ref[3] >= 0 else -ref
        np.testing.assert_allclose(q, ref, atol=1e-12)
        np.testing.assert_allclose(V.quat_to_matrix(r.as_quat()), R, atol=1e-12)
    assert P.quat_to_matrix is V.quat_to_matrix and not hasattr(P, "matrix_to_quat")
    assert P.rigid is V.from_rt
