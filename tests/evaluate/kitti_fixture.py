# ruff: noqa: E501  (calibration lines are kept exactly as KITTI writes them)
"""Fixtures in KITTI's real formats: calibration texts (the 2011_09_26 numbers written in), velodyne
``.bin`` scans of a synthetic street, and the raw-data folder layout with a Monodepth2 split file."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ..calib.fixtures import KITTI_CAM_TO_CAM

DATE = "2011_09_26"

# calib_cam_to_cam.txt of the 2011_09_26 drives (the real values; shared with the calibration tests)
CAM_TO_CAM = KITTI_CAM_TO_CAM

VELO_TO_CAM = """calib_time: 15-Mar-2012 11:37:16
R: 7.533745e-03 -9.999714e-01 -6.166020e-04 1.480249e-02 7.280733e-04 -9.998902e-01 9.998621e-01 7.523790e-03 1.480755e-02
T: -4.069766e-03 -7.631618e-02 -2.717806e-01
delta_f: 0.000000e+00 0.000000e+00
delta_c: 0.000000e+00 0.000000e+00
"""


def fmt(values) -> str:
    return " ".join(f"{float(v):.6e}" for v in np.ravel(values))


def ideal_calibration(fx=721.5377, cx=609.5593, cy=172.854, t02=(0.06, 0.0, 0.0), size=(1242, 375)):
    """(cam_to_cam, velo_to_cam) texts of an ideal rig: zero distortion, identity rectification,
    LiDAR axes permuted onto the camera's (x_c = −y_v, y_c = −z_v, z_c = x_v, no offset),
    camera 02 = camera 00 shifted by ``t02``; P_rect_02 = K·[I | t02]; S = S_rect = ``size``."""
    k = np.array([[fx, 0, cx], [0, fx, cy], [0, 0, 1.0]])
    p = k @ np.hstack([np.eye(3), np.reshape(t02, (3, 1))])
    w, h = size
    c2c = "\n".join([
        "calib_time: 09-Jan-2012 13:57:47",
        f"S_00: {fmt([w, h])}", f"K_00: {fmt(k)}", f"D_00: {fmt(np.zeros(5))}",
        f"R_00: {fmt(np.eye(3))}", f"T_00: {fmt(np.zeros(3))}",
        f"S_rect_00: {fmt([w, h])}", f"R_rect_00: {fmt(np.eye(3))}",
        f"P_rect_00: {fmt(np.hstack([k, np.zeros((3, 1))]))}",
        f"S_02: {fmt([w, h])}", f"K_02: {fmt(k)}", f"D_02: {fmt(np.zeros(5))}",
        f"R_02: {fmt(np.eye(3))}", f"T_02: {fmt(t02)}",
        f"S_rect_02: {fmt([w, h])}", f"R_rect_02: {fmt(np.eye(3))}", f"P_rect_02: {fmt(p)}",
    ]) + "\n"
    r = np.array([[0, -1, 0], [0, 0, -1], [1, 0, 0.0]])
    v2c = f"calib_time: 15-Mar-2012 11:37:16\nR: {fmt(r)}\nT: {fmt(np.zeros(3))}\n"
    return c2c, v2c


def street_scan(rng: np.random.Generator, beams: int = 64, azimuths: int = 1900) -> np.ndarray:
    """A (beams·azimuths, 4) float32 HDL-64-like scan of a street: ground at z = −1.73 m, façades at
    |y| = 6–9 m, a few cars; ranges capped at 100 m with 2 cm noise. ~120k points at the defaults."""
    elev = np.deg2rad(np.linspace(-24.8, 2.0, beams))[:, None]
    az = np.linspace(-np.pi, np.pi, azimuths, endpoint=False)[None, :] + rng.uniform(-1e-3, 1e-3, (beams, 1))
    d = np.stack(np.broadcast_arrays(np.cos(elev) * np.cos(az), np.cos(elev) * np.sin(az), np.sin(elev)), -1)
    rng_ground = np.where(d[..., 2] < -1e-6, -1.73 / np.minimum(d[..., 2], -1e-6), np.inf)
    wall = rng.uniform(6.0, 9.0)
    rng_wall = np.where(np.abs(d[..., 1]) > 1e-6, wall / np.maximum(np.abs(d[..., 1]), 1e-6), np.inf)
    r = np.minimum(rng_ground, rng_wall)
    for _ in range(4):  # cars: boxes seen as vertical planes facing the sensor
        cx, cy = rng.uniform(5, 40), rng.uniform(-4, 4)
        t = cx / np.maximum(d[..., 0], 1e-6)
        hit = (d[..., 0] > 0) & (np.abs(t * d[..., 1] - cy) < 1.0) & (t * d[..., 2] > -1.73) & (t * d[..., 2] < -0.3)
        r = np.where(hit & (t < r), t, r)
    r = np.minimum(r, 100.0) + rng.normal(0, 0.02, r.shape)
    xyz = d * r[..., None]
    refl = rng.uniform(0, 1, r.shape)
    return np.concatenate([xyz, refl[..., None]], -1).reshape(-1, 4).astype(np.float32)


EXTRACT_OFFSET = 2
"""``_extract`` frame j = sync frame + 2 (the raw stream starts two exposures earlier), as matched by timestamps."""


def _timestamps(n: int, t0: float) -> str:
    out = []
    for i in range(n):
        t = t0 + 0.1036 * i
        sec = int(t)
        out.append(f"2011-09-26 13:{2 + sec // 60:02d}:{sec % 60:02d}.{int(round((t - sec) * 1e9)):09d}")
    return "\n".join(out) + "\n"


def write_layout(root: Path, scans: list[np.ndarray], c2c: str = CAM_TO_CAM, v2c: str = VELO_TO_CAM,
                 drive: str = "2011_09_26_drive_0001", images: bool = False, split: str = "eigen") -> list[str]:
    """KITTI raw layout: calibration, ``<drive>_sync/velodyne_points/data/<frame>.bin`` per scan,
    ``image_02/timestamps.txt`` of both streams (the ``_extract`` one starting ``EXTRACT_OFFSET``
    frames earlier, 3 ms jitter), optional ``image_02`` PNGs (``_sync`` 1242×375, ``_extract``
    1392×512), and ``splits/<split>/test_files.txt``. Returns the split lines."""
    import cv2

    root = Path(root)
    day = root / DATE
    day.mkdir(parents=True, exist_ok=True)
    (day / "calib_cam_to_cam.txt").write_text(c2c)
    (day / "calib_velo_to_cam.txt").write_text(v2c)
    n_frames = 3 * len(scans) + 1
    for kind, n, t0 in (("sync", n_frames, 5.0), ("extract", n_frames + EXTRACT_OFFSET, 5.0 - 0.1036 * EXTRACT_OFFSET
                                                                                      + 0.003)):
        d = day / f"{drive}_{kind}" / "image_02"
        d.mkdir(parents=True, exist_ok=True)
        (d / "timestamps.txt").write_text(_timestamps(n, t0))
    lines = []
    for i, scan in enumerate(scans):
        frame = 3 * i + 1
        d = day / f"{drive}_sync" / "velodyne_points" / "data"
        d.mkdir(parents=True, exist_ok=True)
        scan.astype(np.float32).tofile(d / f"{frame:010d}.bin")
        if images:
            for kind, (w, h), j in (("sync", (1242, 375), frame), ("extract", (1392, 512), frame + EXTRACT_OFFSET)):
                idir = day / f"{drive}_{kind}" / "image_02" / "data"
                idir.mkdir(parents=True, exist_ok=True)
                img = (np.random.default_rng(i).uniform(0, 255, (h, w, 3))).astype(np.uint8)
                cv2.imwrite(str(idir / f"{j:010d}.png"), img)
        lines.append(f"{DATE}/{drive}_sync {frame:010d} l")
    sdir = root / "splits" / split
    sdir.mkdir(parents=True, exist_ok=True)
    (sdir / "test_files.txt").write_text("\n".join(lines) + "\n")
    return lines


def disparities_from_gt(gt_maps: list[np.ndarray], rng: np.random.Generator, size=(640, 192)) -> np.ndarray:
    """(n, H, W) float32 disparities of a plausible network: each sparse LiDAR map (H0, W0) filled with
    its nearest point, rows above the scan at 60 m, ×exp(N(0, 0.15)) noise smoothed over ~15 px and a
    per-image scale of exp(N(0, 0.05)), resized to ``size`` (W, H). Metrics come out near Monodepth2's."""
    import cv2
    from scipy import ndimage

    w, h = size
    out = []
    for gt in gt_maps:
        gt = np.asarray(gt, np.float64)
        empty = gt <= 0
        _, (ri, ci) = ndimage.distance_transform_edt(empty, return_indices=True)
        dense = gt[ri, ci]
        top = np.argmax((~empty).any(1))
        dense[:top] = 60.0
        noise = ndimage.gaussian_filter(rng.normal(0, 1, gt.shape), 15)
        noise *= 0.15 / noise.std()
        dense = dense * np.exp(noise + rng.normal(0, 0.05))
        small = cv2.resize(dense.astype(np.float32), (w, h), interpolation=cv2.INTER_AREA)
        out.append((1.0 / np.maximum(small, 0.5)).astype(np.float32))
    return np.stack(out)
