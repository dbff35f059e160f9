"""Geometry of the rendered data, checked with the calibration files the generator wrote."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from urdn_cli.calib.kitti import read_kitti_calib, velo_to_cam
from urdn_cli.data import kitti as K
from urdn_cli.data import kitti_files as KF
from urdn_cli.data import woodscape as WS
from urdn_cli.data.layouts import kitti_raw as KL
from urdn_cli.data.synthetic import lidar as L
from urdn_cli.data.synthetic import presets as P
from urdn_cli.data.synthetic import render as R
from urdn_cli.data.synthetic import trajectory as TR
from urdn_cli.data.synthetic import world as Wd
from urdn_cli.data.synthetic.writer import kitti_cam_to_cam_text, kitti_velo_to_cam_text

DRIVE = "2011_09_26/2011_09_26_drive_0001"


def _rect_projection(date_dir):
    c = read_kitti_calib(date_dir / "calib_cam_to_cam.txt")
    R0 = np.eye(4)
    R0[:3, :3] = c["R_rect_00"].reshape(3, 3)
    return c["P_rect_02"].reshape(3, 4) @ R0 @ velo_to_cam(date_dir / "calib_velo_to_cam.txt")


def _inverse_depth_bilinear(gt, uv, smooth: float | None = None):
    """Bilinear interpolation of 1/depth (exact on planes seen by a pinhole); 0 where a tap is empty,
    and (with ``smooth``) where the four taps differ by more than that fraction (a depth edge)."""
    H, W = gt.shape
    u0, v0 = np.floor(uv[:, 0]).astype(int), np.floor(uv[:, 1]).astype(int)
    ok = (u0 >= 0) & (v0 >= 0) & (u0 + 1 < W) & (v0 + 1 < H)
    u0, v0, fu, fv = u0[ok], v0[ok], uv[ok, 0] - u0[ok], uv[ok, 1] - v0[ok]
    taps = np.stack([gt[v0, u0], gt[v0, u0 + 1], gt[v0 + 1, u0], gt[v0 + 1, u0 + 1]])
    good = (taps > 0).all(0)
    if smooth is not None:
        good &= taps.max(0) <= taps.min(0) * (1 + smooth)
    inv = 1 / np.where(taps > 0, taps, 1)
    i = (inv[0] * (1 - fu) + inv[1] * fu) * (1 - fv) + (inv[2] * (1 - fu) + inv[3] * fu) * fv
    out = np.zeros(len(uv))
    idx = np.nonzero(ok)[0]
    out[idx[good]] = 1 / i[good]
    return out


@pytest.mark.slow  # synthesises a dataset (~2 s)
def test_lidar_lands_on_dense_gt_full_resolution(tmp_path):
    """KITTI-sized rectified frame, nearest pixel: ≥ 95 % of LiDAR points within 1 % of the dense depth,
    projected with P_rect_02 · R_rect_00 · T_velo_to_cam read back from the calibration text written."""
    (tmp_path / "calib_cam_to_cam.txt").write_text(kitti_cam_to_cam_text(P.KITTI_CAM))
    (tmp_path / "calib_velo_to_cam.txt").write_text(kitti_velo_to_cam_text())
    _, rect = P.kitti_rigs()
    traj, world = TR.make(11), Wd.generate(11, -90.0, 150.0)
    Tv = traj.T_world_from_vehicle(0.4)
    frame = R.CameraRenderer(rect.camera, rect.T_vehicle_from_cam).render(world, 0.4, Tv)
    pts = L.scan(world, 0.4, Tv @ rect.T_vehicle_from_lidar, azimuth_step_deg=0.36)
    X = np.c_[pts[:, :3], np.ones(len(pts))] @ _rect_projection(tmp_path).T
    front = X[:, 2] > 1.0
    uv, z = X[front, :2] / X[front, 2:3], X[front, 2]
    u, v = np.rint(uv[:, 0]).astype(int), np.rint(uv[:, 1]).astype(int)
    inside = (u >= 0) & (u < 1242) & (v >= 0) & (v < 375)
    assert inside.sum() > 3000
    gt = frame.depth[v[inside], u[inside]]
    rel = np.abs(gt - z[inside]) / z[inside]
    assert (rel < 0.01).mean() >= 0.95


@pytest.mark.slow  # synthesises a dataset (~2 s)
def test_lidar_lands_on_dense_gt_rectified(kitti_root):
    date = kitti_root / "2011_09_26"
    for f in (1, 2):
        pts = K.read_velodyne(kitti_root / f"{DRIVE}_sync/velodyne_points/data/{f:010d}.bin")
        X = np.c_[pts[:, :3], np.ones(len(pts))] @ _rect_projection(date).T
        front = X[:, 2] > 1.0
        uv, z = X[front, :2] / X[front, 2:3], X[front, 2]
        gt = np.load(kitti_root / f"{DRIVE}_sync/dense_depth/image_02/{f:010d}.npy")
        d = _inverse_depth_bilinear(gt, uv)
        seen = d > 0
        assert seen.sum() > 1000
        rel = np.abs(d[seen] - z[seen]) / z[seen]
        assert (rel < 0.01).mean() >= 0.95
        assert np.median(rel) < 1e-3


@pytest.mark.slow  # synthesises a dataset (~2 s)
def test_lidar_lands_on_dense_gt_raw(kitti_root):
    """Raw camera 02 (brown_conrady, read by urdn_cli.calib), x_02 = R_02·(T_velo_to_cam·x) + T_02."""
    date = kitti_root / "2011_09_26"
    c = read_kitti_calib(date / "calib_cam_to_cam.txt")
    cam = KL.kitti_camera(date, "02", raw=True)
    T02 = np.eye(4)
    T02[:3, :3], T02[:3, 3] = c["R_02"].reshape(3, 3), c["T_02"]
    Tr = velo_to_cam(date / "calib_velo_to_cam.txt")
    pts = K.read_velodyne(kitti_root / f"{DRIVE}_sync/velodyne_points/data/{1:010d}.bin")
    Xc = (np.c_[pts[:, :3], np.ones(len(pts))] @ (T02 @ Tr).T)[:, :3]
    uv, valid = cam.project(Xc)
    keep = valid & (Xc[:, 2] > 1.0)
    j = KL.extract_frame(kitti_root, f"{DRIVE}_sync", "02", 1)
    gt = np.load(kitti_root / f"{DRIVE}_extract/dense_depth/image_02/{j:010d}.npy")
    d = _inverse_depth_bilinear(gt, uv[keep])
    seen = d > 0
    assert seen.sum() > 1000
    rel = np.abs(d[seen] - Xc[keep, 2][seen]) / Xc[keep, 2][seen]
    assert (rel < 0.01).mean() >= 0.95


@pytest.mark.slow  # synthesises a dataset (~2 s)
def test_lidar_lands_on_dense_gt_woodscape(woodscape_root):
    """LiDAR in the vehicle frame, camera from the WoodScape JSON (intrinsic and extrinsic)."""
    iid = "00001_FV"
    cam = WS.woodscape_camera(woodscape_root / f"calibration_data/calibration/{iid}.json")
    T_vehicle_from_cam = np.asarray(cam.extrinsics["T_ref_from_cam"], dtype=np.float64)
    pts = K.read_velodyne(woodscape_root / f"synthetic_gt/lidar/{iid}.bin")
    Xc = (np.c_[pts[:, :3], np.ones(len(pts))] @ np.linalg.inv(T_vehicle_from_cam).T)[:, :3]
    uv, valid = cam.project(Xc)
    gt = np.load(woodscape_root / f"synthetic_gt/dense_distance/{iid}.npy")
    keep = valid & (np.linalg.norm(Xc, axis=1) > 1.0)
    landed = _inverse_depth_bilinear(gt, uv[keep]) > 0
    d = _inverse_depth_bilinear(gt, uv[keep], smooth=0.1)  # leave out depth edges: 0.7° pixels
    seen = d > 0
    assert seen.sum() > 0.8 * landed.sum()
    rng = np.linalg.norm(Xc[keep], axis=1)
    assert seen.sum() > 2000
    rel = np.abs(d[seen] - rng[seen]) / rng[seen]
    assert (rel < 0.01).mean() >= 0.95
    # past 90° from the optical axis the fisheye still sees the world, and the points land there too
    wide = Xc[keep][seen, 2] < 0
    assert wide.sum() > 20
    assert (rel[wide] < 0.01).mean() >= 0.9


def test_raw_and_rectified_frames_agree(kitti_root):
    """Every rectified pixel's 3-D point, moved into raw camera 02, has the raw frame's distance there."""
    date = kitti_root / "2011_09_26"
    c = read_kitti_calib(date / "calib_cam_to_cam.txt")
    rect = KL.kitti_camera(date, "02", raw=False)
    raw = KL.kitti_camera(date, "02", raw=True)
    Pm = c["P_rect_02"].reshape(3, 4)
    t = np.linalg.solve(Pm[:, :3], Pm[:, 3])
    T_rect_from_00 = np.eye(4)
    T_rect_from_00[:3, :3], T_rect_from_00[:3, 3] = c["R_rect_00"].reshape(3, 3), t
    T_02_from_00 = np.eye(4)
    T_02_from_00[:3, :3], T_02_from_00[:3, 3] = c["R_02"].reshape(3, 3), c["T_02"]
    T = T_02_from_00 @ np.linalg.inv(T_rect_from_00)
    dist_rect = np.load(kitti_root / f"{DRIVE}_sync/dense_distance/image_02/{2:010d}.npy")
    j = KL.extract_frame(kitti_root, f"{DRIVE}_sync", "02", 2)
    dist_raw = np.load(kitti_root / f"{DRIVE}_extract/dense_distance/image_02/{j:010d}.npy")
    rgb_rect = _png(kitti_root / f"{DRIVE}_sync/image_02/data/{2:010d}.png")
    rgb_raw = _png(kitti_root / f"{DRIVE}_extract/image_02/data/{j:010d}.png")
    rays, ok = rect.unproject(rect.pixel_grid())
    hit = ok & (dist_rect > 0)
    X = rays[hit] * dist_rect[hit][:, None]
    Xr = X @ T[:3, :3].T + T[:3, 3]
    uv, valid = raw.project(Xr)
    u, v = np.rint(uv[:, 0]).astype(int), np.rint(uv[:, 1]).astype(int)
    inside = valid & (u >= 1) & (u < raw.width - 1) & (v >= 1) & (v < raw.height - 1)
    assert inside.mean() > 0.9  # the rectified view lies inside the raw one
    d = dist_raw[v[inside], u[inside]]
    rel = np.abs(d - np.linalg.norm(Xr[inside], axis=1)) / np.linalg.norm(Xr[inside], axis=1)
    assert (rel < 0.02).mean() > 0.9
    colour = np.abs(rgb_raw[v[inside], u[inside]] - rgb_rect[hit][inside]).mean(-1)
    assert np.median(colour) < 0.06


def _png(path):
    import cv2

    return cv2.imread(str(path))[..., ::-1].astype(np.float64) / 255


def test_road_plane_matches_analytic_plane(kitti_root):
    """Pixels whose ray meets the road within the ego lane, 3–15 m ahead: GT distance = h / (−ray·up)."""
    date = kitti_root / "2011_09_26"
    raw = KL.kitti_camera(date, "02", raw=True)
    raw_rig, _ = P.kitti_rigs()
    Tvc = raw_rig.T_vehicle_from_cam  # the mount written into the calibration (camera 02, 1.65 m up)
    rays, ok = raw.unproject(raw.pixel_grid())
    rv = rays @ Tvc[:3, :3].T  # vehicle frame
    h = Tvc[2, 3]
    assert h == pytest.approx(1.65, abs=1e-9)
    with np.errstate(divide="ignore", invalid="ignore"):
        s = np.where(rv[..., 2] < -1e-6, h / -rv[..., 2], np.inf)
    ground = Tvc[:3, 3] + rv * s[..., None]
    region = ok & np.isfinite(s) & (ground[..., 0] > 3) & (ground[..., 0] < 15) & (np.abs(ground[..., 1]) < 0.8)
    assert region.sum() > 500
    for j in (1, 2, 3):
        gt = np.load(kitti_root / f"{DRIVE}_extract/dense_distance/image_02/{j:010d}.npy")
        rel = np.abs(gt[region] - s[region]) / s[region]
        assert (rel < 1e-4).mean() > 0.99


def test_velocities_integrate_to_poses(kitti_root):
    """OXTS speeds integrated over time give the distance between OXTS (lat/lon) poses; yaw rates the
    change of heading; and the vehicle drives at 3–15 m/s."""
    ts, rec = KL.read_drive_oxts(kitti_root / f"{DRIVE}_sync")
    poses = KF.oxts_poses(rec)
    step = np.linalg.norm(np.diff(poses[:, :3, 3], axis=0), axis=1)
    dt = np.diff(ts)
    travelled = 0.5 * (rec[1:, 8] + rec[:-1, 8]) * dt
    np.testing.assert_allclose(travelled, step, rtol=2e-3)
    np.testing.assert_allclose(0.5 * (rec[1:, 22] + rec[:-1, 22]) * dt, np.diff(rec[:, 5]), atol=2e-5)
    assert ((rec[:, 8] >= 3) & (rec[:, 8] <= 15)).all()
    # the heading in the poses is the OXTS yaw
    yaw = np.arctan2(poses[:, 1, 0], poses[:, 0, 0]) + rec[0, 5]
    np.testing.assert_allclose(yaw, rec[:, 5], atol=1e-9)


def test_trajectory_derivatives_match_finite_differences():
    tr = TR.make(7)
    t = np.linspace(0, 5, 11)
    e = 1e-5
    s, sp, sm = tr.state(t), tr.state(t + e), tr.state(t - e)
    pos_rate = np.linalg.norm(sp["position"] - sm["position"], axis=1) / (2 * e)
    np.testing.assert_allclose(s["speed"], pos_rate, rtol=1e-6)
    np.testing.assert_allclose(s["yaw_rate"], (sp["yaw"] - sm["yaw"]) / (2 * e), rtol=1e-4, atol=1e-9)
    np.testing.assert_allclose(s["accel_forward"], (sp["speed"] - sm["speed"]) / (2 * e), rtol=1e-4, atol=1e-7)


def test_mercator_round_trip_matches_devkit_formula():
    scale = np.cos(np.radians(49.0))
    mx, my = KF.latlon_to_mercator(49.0, 8.4, scale)
    # KITTI devkit: mx = s·lon·π·er/180, my = s·er·log(tan((90+lat)·π/360))
    assert mx == pytest.approx(scale * 8.4 * np.pi * 6378137.0 / 180)
    assert my == pytest.approx(scale * 6378137.0 * np.log(np.tan((90 + 49.0) * np.pi / 360)))
    lat, lon = KF.mercator_to_latlon(mx + 10.0, my - 5.0, scale)
    mx2, my2 = KF.latlon_to_mercator(lat, lon, scale)
    assert mx2 - mx == pytest.approx(10.0, abs=1e-6)
    assert my2 - my == pytest.approx(-5.0, abs=1e-6)


def test_camera_heights_and_velodyne_pose():
    raw, rect = P.kitti_rigs()
    assert raw.T_vehicle_from_cam[2, 3] == pytest.approx(1.65, abs=1e-12)
    # KITTI's Velodyne sits about 1.73 m above the road, 0.27 m behind the cameras
    assert raw.T_vehicle_from_lidar[2, 3] == pytest.approx(1.73, abs=0.01)
    cam00_in_velo = -np.asarray(P.KITTI_VELO_R).reshape(3, 3).T @ np.asarray(P.KITTI_VELO_T)
    np.testing.assert_allclose(cam00_in_velo, [0.2729, -0.0020, -0.0723], atol=1e-4)
    # the rectified and raw camera-02 centres are millimetres apart (KITTI's rectification)
    assert np.linalg.norm(raw.T_vehicle_from_cam[:3, 3] - rect.T_vehicle_from_cam[:3, 3]) < 0.005
    # R_rect_02 · R_02 = R_rect_00 in KITTI's numbers: all rectified cameras share one orientation
    c = P.KITTI_CAM
    Rr = np.reshape(c["02"]["R_rect"], (3, 3)) @ np.reshape(c["02"]["R"], (3, 3))
    np.testing.assert_allclose(Rr, np.reshape(c["00"]["R_rect"], (3, 3)), atol=1e-6)


def test_woodscape_mount_is_the_json_extrinsic():
    T = P.woodscape_T_vehicle_from_cam()
    # optical axis points forward and ~23° down; the camera sits on the front bumper
    z = T[:3, 2]
    assert z[0] > 0.9 and z[2] < -0.3
    np.testing.assert_allclose(T[:3, 3], [3.7484, 0.0, 0.66017])
    from urdn_cli.calib._values import matrix_to_quat

    q = matrix_to_quat(T[:3, :3])
    np.testing.assert_allclose(P.quat_to_matrix(q), T[:3, :3], atol=1e-12)


def test_static_world_is_static_and_the_dynamic_car_moves():
    """Same pose at two times: identical frames without --dynamic; only the moving car differs with it."""
    raw, _ = P.kitti_rigs()
    cam = raw.camera.scaled(174, 64)
    tr = TR.make(2)
    r = R.CameraRenderer(cam, raw.T_vehicle_from_cam)
    Tv = tr.T_world_from_vehicle(0.0)
    for dynamic in (False, True):
        world = Wd.generate(2, -90.0, 150.0, dynamic=dynamic)
        a, b = r.render(world, 0.0, Tv), r.render(world, 1.0, Tv)
        diff = np.abs(a.distance - b.distance) > 1e-3
        if dynamic:
            assert 0.002 < diff.mean() < 0.2
            from scipy.ndimage import binary_dilation

            near_car = binary_dilation(diff, iterations=2)  # anti-aliasing taps reach out a pixel
            changed = np.abs(a.rgb - b.rgb).max(-1) > 0
            assert changed.sum() >= diff.sum()
            # colours change only where the car is (or was), up to slivers thinner than a pixel
            assert (changed & ~near_car).mean() < 0.002
        else:
            assert not diff.any()
            np.testing.assert_array_equal(a.rgb, b.rgb)


def test_photometric_consistency_between_frames(kitti_root):
    """Warp frame t+1 into frame t with the dense GT and the OXTS poses: colours agree (Lambertian,
    time-constant shading), as self-supervised training needs."""
    date = kitti_root / "2011_09_26"
    cam = KL.kitti_camera(date, "02", raw=False)
    ts, rec = KL.read_drive_oxts(kitti_root / f"{DRIVE}_sync")
    poses = KF.oxts_poses(rec)
    _, rect = P.kitti_rigs()
    Tvc = rect.T_vehicle_from_cam
    T = np.linalg.inv(poses[2] @ Tvc) @ (poses[1] @ Tvc)  # camera at t=1 -> camera at t=2
    dist = np.load(kitti_root / f"{DRIVE}_sync/dense_distance/image_02/{1:010d}.npy")
    a = _png(kitti_root / f"{DRIVE}_sync/image_02/data/{1:010d}.png")
    b = _png(kitti_root / f"{DRIVE}_sync/image_02/data/{2:010d}.png")
    rays, ok = cam.unproject(cam.pixel_grid())
    hit = ok & (dist > 0) & (dist < 40)
    X = rays[hit] * dist[hit][:, None] @ T[:3, :3].T + T[:3, 3]
    uv, valid = cam.project(X)
    u, v = np.rint(uv[:, 0]).astype(int), np.rint(uv[:, 1]).astype(int)
    inside = valid & (u >= 0) & (u < cam.width) & (v >= 0) & (v < cam.height)
    err = np.abs(b[v[inside], u[inside]] - a[hit][inside]).mean(-1)
    assert inside.sum() > 0.5 * hit.sum()
    assert np.median(err) < 0.05


def test_raycast_matches_brute_force():
    """Tile-culled casting equals a plain float64 loop over every primitive (independent reference)."""
    world = Wd.generate(4, -30.0, 60.0, dynamic=True)
    rng = np.random.default_rng(0)
    origin = np.array([5.0, -1.7, 1.6])
    d = rng.normal(size=(32, 40, 3))
    d[..., 2] = np.abs(d[..., 2]) * rng.choice([-1, 1], size=(32, 40)) * 0.3
    d /= np.linalg.norm(d, axis=-1, keepdims=True)
    d = np.sort(d.reshape(-1, 3), axis=0).reshape(32, 40, 3)  # keep neighbours similar (tile cones)
    d /= np.linalg.norm(d, axis=-1, keepdims=True)
    from urdn_cli.data.synthetic.raycast import cast

    hits = cast(world, 0.5, origin, torch.as_tensor(d, dtype=torch.float32), torch.ones(32, 40, dtype=torch.bool))
    ref = np.full(d.shape[:2], np.inf)
    rays = d.reshape(-1, 3)
    best = np.full(len(rays), np.inf)
    with np.errstate(divide="ignore", invalid="ignore"):
        tg = np.where(rays[:, 2] < 0, -origin[2] / rays[:, 2], np.inf)
        best = np.minimum(best, tg)
        lo, hi = world.boxes_at(0.5)
        for a, b in zip(lo - origin, hi - origin, strict=True):
            t1, t2 = a / rays, b / rays
            tn, tf = np.minimum(t1, t2).max(1), np.maximum(t1, t2).min(1)
            best = np.where((tn <= tf) & (tn > 1e-4) & (tn < best), tn, best)
        for (cx, cy), r, hgt in zip(world.cyl_centre - origin[:2], world.cyl_radius, world.cyl_height, strict=True):
            A = rays[:, 0] ** 2 + rays[:, 1] ** 2
            B = rays[:, 0] * cx + rays[:, 1] * cy
            disc = B * B - A * (cx * cx + cy * cy - r * r)
            t = (B - np.sqrt(np.maximum(disc, 0))) / A
            z = origin[2] + t * rays[:, 2]
            best = np.where((disc > 0) & (t > 1e-4) & (z >= 0) & (z <= hgt) & (t < best), t, best)
    ref = best.reshape(d.shape[:2])
    got = hits.distance.double().numpy()
    finite = np.isfinite(ref)
    assert finite.mean() > 0.3
    np.testing.assert_array_equal(np.isfinite(got), finite)
    np.testing.assert_allclose(got[finite], ref[finite], rtol=1e-4)


def test_read_velodyne_rejects_a_truncated_scan(tmp_path):
    """18 bytes hold four whole float32 values, but not a whole 16-byte point: a truncated file,
    which np.fromfile alone would read as one point."""
    from urdn_cli.errors import UserError

    (tmp_path / "cut.bin").write_bytes(np.arange(4, dtype=np.float32).tobytes() + b"\0\0")
    with pytest.raises(UserError, match="cut.bin.*18 bytes|18 bytes.*cut.bin"):
        K.read_velodyne(tmp_path / "cut.bin")
    (tmp_path / "ok.bin").write_bytes(np.arange(8, dtype=np.float32).tobytes())
    assert K.read_velodyne(tmp_path / "ok.bin").tolist() == [[0, 1, 2, 3], [4, 5, 6, 7]]
