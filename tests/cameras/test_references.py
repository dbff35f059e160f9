"""Cross-checks against independent references (OpenCV), degenerate cases and real cameras."""

from __future__ import annotations

import math

import cv2
import numpy as np
import pytest

from urdn_cli.cameras import create

from .cases import CASES


def cam_of(case: str):
    model, w, h, p = CASES[case]
    return create(model, w, h, **p)


def random_points(n: int, max_theta: float, seed: int = 0) -> np.ndarray:
    rng = np.random.default_rng(seed)
    theta = rng.uniform(0, max_theta, n)
    phi = rng.uniform(0, 2 * np.pi, n)
    dist = rng.uniform(0.5, 50, n)
    return dist[:, None] * np.stack([np.sin(theta) * np.cos(phi), np.sin(theta) * np.sin(phi), np.cos(theta)], -1)


def test_brown_conrady_matches_cv2_project_points():
    cam = cam_of("brown_conrady_kitti02")
    p = cam.params
    K = np.array([[p["fx"], 0, p["cx"]], [0, p["fy"], p["cy"]], [0, 0, 1]])
    D = np.array([p["k1"], p["k2"], p["p1"], p["p2"], p["k3"]])
    X = random_points(2000, math.radians(45))
    ref, _ = cv2.projectPoints(X.reshape(-1, 1, 3), np.zeros(3), np.zeros(3), K, D)
    uv, valid = cam.project(X)
    assert valid.all()
    np.testing.assert_allclose(uv, ref.reshape(-1, 2), rtol=0, atol=1e-9)


def test_brown_conrady_unproject_matches_cv2_undistort_points():
    cam = cam_of("brown_conrady_kitti02")
    p = cam.params
    K = np.array([[p["fx"], 0, p["cx"]], [0, p["fy"], p["cy"]], [0, 0, 1]])
    D = np.array([p["k1"], p["k2"], p["p1"], p["p2"], p["k3"]])
    grid = cam.pixel_grid()[::16, ::16].reshape(-1, 2)
    crit = (cv2.TERM_CRITERIA_COUNT + cv2.TERM_CRITERIA_EPS, 100, 1e-14)
    ref = cv2.undistortPoints(grid.reshape(-1, 1, 2), K, D, criteria=crit).reshape(-1, 2)
    rays, valid = cam.unproject(grid)
    assert valid.all()
    np.testing.assert_allclose(rays[:, :2] / rays[:, 2:], ref, rtol=0, atol=1e-9)


def test_kannala_brandt_matches_cv2_fisheye_below_90_degrees():
    cam = cam_of("kannala_brandt_190")
    p = cam.params
    K = np.array([[p["fx"], 0, p["cx"]], [0, p["fy"], p["cy"]], [0, 0, 1]])
    D = np.array([p["k1"], p["k2"], p["k3"], p["k4"]])
    X = random_points(2000, math.radians(89))
    ref, _ = cv2.fisheye.projectPoints(X.reshape(-1, 1, 3), np.zeros(3), np.zeros(3), K, D)
    uv, valid = cam.project(X)
    assert valid.all()
    np.testing.assert_allclose(uv, ref.reshape(-1, 2), rtol=0, atol=1e-8)


@pytest.mark.parametrize("case", ["ucm_xi_below_1", "ucm_xi_above_1"])
def test_ucm_matches_cv2_omnidir_mei_with_zero_distortion(case):
    cam = cam_of(case)
    p = cam.params
    K = np.array([[p["fx"], 0, p["cx"]], [0, p["fy"], p["cy"]], [0, 0, 1]])
    X = random_points(2000, min(cam.max_theta - 0.01, math.radians(120)))
    ref, _ = cv2.omnidir.projectPoints(X.reshape(-1, 1, 3), np.zeros(3), np.zeros(3), K, p["xi"], np.zeros(4))
    uv, valid = cam.project(X)
    assert valid.all()
    np.testing.assert_allclose(uv, ref.reshape(-1, 2), rtol=0, atol=1e-8)


def test_brown_conrady_with_zero_distortion_is_rectilinear():
    bc = create("brown_conrady", 640, 480, fx=500, fy=490, cx=320.5, cy=239.5, k1=0, k2=0, p1=0, p2=0, k3=0)
    rl = create("rectilinear", 640, 480, fx=500, fy=490, cx=320.5, cy=239.5)
    X = random_points(500, math.radians(60))
    np.testing.assert_allclose(bc.project(X)[0], rl.project(X)[0], atol=1e-10)
    grid = bc.pixel_grid()[::13, ::13]
    np.testing.assert_allclose(bc.unproject(grid)[0], rl.unproject(grid)[0], atol=1e-14)


def test_kannala_brandt_with_zero_k_is_equidistant():
    kb = create("kannala_brandt", 800, 800, fx=250, fy=250, cx=400, cy=400, k1=0, k2=0, k3=0, k4=0)
    theta = np.linspace(0, math.radians(170), 50)
    X = np.stack([np.sin(theta), np.zeros_like(theta), np.cos(theta)], -1)
    uv, valid = kb.project(X)
    assert valid.all()
    np.testing.assert_allclose(uv[:, 0], 400 + 250 * theta, atol=1e-10)
    np.testing.assert_allclose(uv[:, 1], 400, atol=1e-10)


def test_stereographic_is_ucm_with_xi_one():
    st = create("stereographic", 800, 800, fx=250, fy=240, cx=400, cy=400)
    ucm = create("ucm", 800, 800, fx=500, fy=480, cx=400, cy=400, xi=1.0)  # r = sinθ/(1+cosθ) = tan(θ/2)
    X = random_points(500, math.radians(175))
    np.testing.assert_allclose(st.project(X)[0], ucm.project(X)[0], atol=1e-9)
    grid = st.pixel_grid()[::29, ::29]
    np.testing.assert_allclose(st.unproject(grid)[0], ucm.unproject(grid)[0], atol=1e-12)


def test_hand_values():
    # rectilinear: (1, 2, 4) -> (fx/4 + cx, 2fy/4 + cy)
    rl = create("rectilinear", 100, 100, fx=100, fy=50, cx=10, cy=20)
    np.testing.assert_allclose(rl.project(np.array([1.0, 2.0, 4.0]))[0], [35.0, 45.0])
    # stereographic at θ = 90°: r = 2 tan 45° = 2
    st = create("stereographic", 100, 100, fx=10, fy=10, cx=0, cy=0)
    np.testing.assert_allclose(st.project(np.array([1.0, 0.0, 0.0]))[0], [20.0, 0.0], atol=1e-12)
    # polynomial at θ = 1 rad straight down: ρ = k1+k2+k3+k4, v = cy + aspect·ρ
    po = create("polynomial", 100, 100, k1=300, k2=-30, k3=40, k4=-5, cx=50, cy=40, aspect_ratio=1.1)
    X = np.array([0.0, math.sin(1.0), math.cos(1.0)])
    np.testing.assert_allclose(po.project(X)[0], [50.0, 40 + 1.1 * 305], atol=1e-10)
    # double sphere at θ = 90° with ξ=0, α=0.5: r = 1/(0.5·1 + 0.5·0) = 2
    ds = create("double_sphere", 100, 100, fx=10, fy=10, cx=0, cy=0, xi=0.0, alpha=0.5)
    np.testing.assert_allclose(ds.project(np.array([1.0, 0.0, 0.0]))[0], [20.0, 0.0], atol=1e-12)


def test_real_kitti_camera_02_unprojects_every_pixel():
    cam = cam_of("brown_conrady_kitti02")
    grid = cam.pixel_grid()
    rays, valid = cam.unproject(grid)
    assert valid.all()
    uv, _ = cam.project(rays)
    assert np.abs(uv - grid).max() <= 1e-9


def test_real_woodscape_fv_unprojects_every_pixel_corners_near_113_degrees():
    cam = cam_of("polynomial_woodscape_fv")
    grid = cam.pixel_grid()
    rays, valid = cam.unproject(grid)
    assert valid.all()
    theta = np.degrees(np.arccos(rays[..., 2]))
    for corner in (theta[0, 0], theta[0, -1], theta[-1, 0], theta[-1, -1]):
        assert 111.0 < corner < 115.0
    assert np.abs(cam.project(rays)[0] - grid).max() <= 1e-9
    assert cam.fov_deg()["horizontal"] > 185.0


def test_real_euroc_double_sphere_unprojects_every_pixel():
    cam = cam_of("double_sphere_euroc")
    grid = cam.pixel_grid()
    rays, valid = cam.unproject(grid)
    assert valid.all()
    assert np.abs(cam.project(rays)[0] - grid).max() <= 1e-9


@pytest.mark.parametrize("case", ["mei_euroc_vins", "mei_xi_below_1"])
def test_mei_matches_cv2_omnidir_project_points(case):
    cam = cam_of(case)
    p = cam.params
    K = np.array([[p["fx"], 0, p["cx"]], [0, p["fy"], p["cy"]], [0, 0, 1]])
    D = np.array([p["k1"], p["k2"], p["p1"], p["p2"]])
    X = random_points(3000, cam.max_theta - 1e-3, seed=4)
    ref, _ = cv2.omnidir.projectPoints(X.reshape(-1, 1, 3), np.zeros(3), np.zeros(3), K, p["xi"], D)
    uv, valid = cam.project(X)
    assert valid.all()
    np.testing.assert_allclose(uv, ref.reshape(-1, 2), rtol=0, atol=1e-9)


@pytest.mark.parametrize("case", ["mei_euroc_vins", "mei_xi_below_1"])
def test_mei_unproject_matches_cv2_omnidir_undistort_points(case):
    """cv2.omnidir.undistortPoints with R = I gives the ray's perspective (x/z, y/z); compared in
    pixels of a unit-focal plane where z > 0 (all of EuRoC's image, the front of the wide one)."""
    cam = cam_of(case)
    p = cam.params
    K = np.array([[p["fx"], 0, p["cx"]], [0, p["fy"], p["cy"]], [0, 0, 1]])
    D = np.array([p["k1"], p["k2"], p["p1"], p["p2"]])
    grid = cam.pixel_grid()[::8, ::8].reshape(-1, 2)
    ref = cv2.omnidir.undistortPoints(grid.reshape(-1, 1, 2), K, D, np.array([[p["xi"]]]), np.eye(3)).reshape(-1, 2)
    rays, valid = cam.unproject(grid)
    assert valid.all()
    front = rays[:, 2] > 0.2
    assert front.mean() > 0.9
    np.testing.assert_allclose((rays[:, :2] / rays[:, 2:])[front], ref[front], rtol=0, atol=1e-9)
    # and back through cv2's projection: every pixel to 1e-9 px, behind-the-plane rays included
    back, _ = cv2.omnidir.projectPoints(rays.reshape(-1, 1, 3), np.zeros(3), np.zeros(3), K, p["xi"], D)
    np.testing.assert_allclose(back.reshape(-1, 2), grid, rtol=0, atol=1e-9)


def test_mei_without_distortion_is_ucm():
    mei = create("mei", 752, 480, fx=700, fy=698, cx=376, cy=240, xi=0.9, k1=0, k2=0, p1=0, p2=0)
    ucm = create("ucm", 752, 480, fx=700, fy=698, cx=376, cy=240, xi=0.9)
    X = random_points(500, ucm.max_theta - 0.01)
    np.testing.assert_allclose(mei.project(X)[0], ucm.project(X)[0], rtol=0, atol=1e-9)
    grid = mei.pixel_grid()[::13, ::13]
    np.testing.assert_allclose(mei.unproject(grid)[0], ucm.unproject(grid)[0], rtol=0, atol=1e-12)
    assert abs(mei.max_theta - ucm.max_theta) < 1e-12
