"""LiDAR scans -> sparse ground-truth depth maps, through the evaluated camera.

Two projections, both vectorised over the whole scan:

* ``rectified_gt`` is Monodepth2's ``generate_depth_map(calib_dir, velo, cam, vel_depth=True)``:
  drop points with LiDAR forward ``x < 0``; project with ``P_velo2im = P_rect_0c · R_rect_00 ·
  velo_to_cam``; depth = the LiDAR's forward ``x``; pixel = ``round(u) − 1, round(v) − 1`` (KITTI's
  MATLAB rounding, numpy's half-to-even ``round``); keep the nearest point per pixel.
  One deliberate difference: Monodepth2 groups duplicates with ``sub2ind(shape, r, c) =
  r·(W−1) + c − 1``, which also merges pixel (r, W−1) with (r+1, 0); urdn keeps the nearest point of
  each pixel. The two maps therefore agree everywhere except possibly in the first and last column,
  which the Garg crop excludes, so Eigen-split metrics are identical.
* ``raw_gt`` transforms the scan into the camera frame with a 4×4 ``T_cam_from_velo`` and projects
  it with ``Camera.project`` (any lens model, e.g. brown_conrady with KITTI's K_02/D_02 at the raw
  1392×512). The value is the camera z-depth, or the distance along the ray for ``value="distance"``
  (fisheye). The pixel is ``round(u) + index_offset``: ``-1`` reproduces the KITTI rounding above
  (so a camera with zero distortion and identity rectification gives the rectified map exactly),
  ``0`` is urdn's own convention (centre of the top-left pixel at (0, 0)).

Maps are returned as ``SparseDepth`` (flat pixel indices and values): a KITTI scan fills ~5 % of
the pixels, so a 697-frame set caches in ~100 MB instead of 1.3 GB.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ..errors import UserError
from .protocol import crop_bounds
from .sparse import SparseDepth

KITTI_INDEX_OFFSET = -1
"""Monodepth2/KITTI devkit: pixel index = round(coordinate) − 1."""

ROUNDING = {"kitti": -1, "centre": 0}
"""``--rounding``: ``kitti`` = Monodepth2's round(x) − 1; ``centre`` = round(x), urdn's convention
(centre of the top-left pixel at (0, 0), which is how ``urdn synth`` renders its images)."""


def load_velodyne(path: str | Path) -> np.ndarray:
    """A KITTI ``.bin`` scan -> (N, 4) float32 (x forward, y left, z up, reflectance); the dataset
    reader's, which rejects truncated files."""
    from ..data.kitti import read_velodyne

    return read_velodyne(path)


def nearest_per_pixel(flat: np.ndarray, value: np.ndarray, shape: tuple[int, int]) -> SparseDepth:
    """Keep the smallest ``value`` of every pixel. ``flat`` (M,) int flat indices, ``value`` (M,) ≥ 0.

    One sort of the 64-bit key ``flat << 32 | bits(float32 value)``: the bit pattern of a
    non-negative float32 orders like the float, so the first entry of each pixel is its nearest.
    """
    val = np.maximum(np.asarray(value, np.float32), np.float32(0)) + np.float32(0)  # no -0.0
    if val.size and np.isnan(val).any():
        raise ValueError("depth values must not be NaN")
    key = (np.asarray(flat, np.int64) << 32) | val.view(np.uint32).astype(np.int64)
    key.sort()
    f = key >> 32
    keep = np.ones(f.shape, bool)
    keep[1:] = f[1:] != f[:-1]
    kept = key[keep]
    return SparseDepth(shape, kept >> 32, (kept & 0xFFFFFFFF).astype(np.uint32).view(np.float32))


def _to_pixels(u: np.ndarray, v: np.ndarray, value: np.ndarray, shape: tuple[int, int],
               index_offset: int) -> SparseDepth:
    h, w = shape
    with np.errstate(invalid="ignore"):
        ui = np.round(u) + index_offset
        vi = np.round(v) + index_offset
        ok = (ui >= 0) & (vi >= 0) & (ui < w) & (vi < h)
    ui, vi, val = ui[ok].astype(np.int64), vi[ok].astype(np.int64), value[ok]
    # Monodepth2: depth[depth < 0] = 0 (a pixel whose nearest point is behind stays empty)
    sparse = nearest_per_pixel(vi * w + ui, val, shape)
    pos = sparse.value > 0
    return SparseDepth(shape, sparse.index[pos], sparse.value[pos])


RECT_VALUES = ("lidar_x", "depth")
"""What a rectified map holds: ``lidar_x`` = the LiDAR's forward x (Monodepth2's ``vel_depth=True``),
``depth`` = the z of the point in the rectified camera's own frame (the third row of ``P_velo2im``,
since ``P_rect = K·[I | t]`` with K's last row (0, 0, 1)): the quantity a depth network predicts."""


def _rect_project(velo: np.ndarray, p_velo2im: np.ndarray) -> tuple[np.ndarray, ...]:
    """(u, v, z, lidar x, kept) of the points with LiDAR ``x >= 0``: pixel coordinates through ``p_velo2im``
    (3, 4), camera z (the homogeneous denominator), forward x, and the (N,) bool mask of kept points."""
    velo = np.asarray(velo)
    keep = velo[:, 0] >= 0
    # column-wise float64 arithmetic: an (N, 3) @ (3, 3) matmul is ~30x slower for skinny inputs
    x, y, z = (velo[:, i][keep].astype(np.float64) for i in range(3))
    p = np.asarray(p_velo2im, np.float64)
    num_u = p[0, 0] * x + p[0, 1] * y + p[0, 2] * z + p[0, 3]
    num_v = p[1, 0] * x + p[1, 1] * y + p[1, 2] * z + p[1, 3]
    den = p[2, 0] * x + p[2, 1] * y + p[2, 2] * z + p[2, 3]
    with np.errstate(divide="ignore", invalid="ignore"):
        u = num_u / den
        v = num_v / den
    return u, v, den, x, keep


def rectified_gt(velo: np.ndarray, p_velo2im: np.ndarray, shape: tuple[int, int],
                 index_offset: int = KITTI_INDEX_OFFSET, value: str = "lidar_x") -> SparseDepth:
    """Monodepth2's generate_depth_map with ``vel_depth=True`` (see module docstring).

    ``velo`` (N, 4) or (N, 3) LiDAR points; ``p_velo2im`` (3, 4); ``shape`` (H, W);
    ``index_offset`` −1 for Monodepth2's rounding (the default), 0 for urdn's pixel centres;
    ``value`` one of ``RECT_VALUES`` (``lidar_x``, Monodepth2's, is the default).
    """
    if value not in RECT_VALUES:
        raise ValueError(f"value must be one of {', '.join(RECT_VALUES)}, got {value!r}")
    u, v, den, x, _keep = _rect_project(velo, p_velo2im)
    return _to_pixels(u, v, x if value == "lidar_x" else den, shape, index_offset)


def raw_gt(velo: np.ndarray, cam_from_velo: np.ndarray, camera, value: str = "depth",
           index_offset: int = KITTI_INDEX_OFFSET) -> SparseDepth:
    """LiDAR points through any ``Camera`` at its own size.

    ``velo`` (N, 4) or (N, 3); ``cam_from_velo`` (4, 4); ``value``: ``"depth"`` (camera z) or
    ``"distance"`` (range along the ray). Points outside the model's domain are dropped.
    """
    if value not in ("depth", "distance"):
        raise ValueError(f"value must be 'depth' or 'distance', got {value!r}")
    t = np.asarray(cam_from_velo, np.float64)
    xyz = np.asarray(velo)[:, :3].astype(np.float64) @ t[:3, :3].T + t[:3, 3]
    if not camera.spec.wide:
        xyz = xyz[xyz[:, 2] > 0]
    uv, valid = camera.project(xyz)
    xyz, uv = xyz[valid], uv[valid]
    val = xyz[:, 2] if value == "depth" else np.linalg.norm(xyz, axis=1)
    return _to_pixels(uv[:, 0], uv[:, 1], val, (camera.height, camera.width), index_offset)


def read_depth_png(path: str | Path) -> SparseDepth:
    """KITTI's annotated depth (uint16 PNG, metres × 256, 0 = none) -> SparseDepth."""
    import cv2

    from ..images import read_image

    img = read_image(path, cv2.IMREAD_UNCHANGED, "depth PNG")
    if img.dtype != np.uint16 or img.ndim != 2:
        raise UserError(f"a KITTI depth PNG must be single-channel uint16, got {img.dtype} {img.shape}", path)
    return SparseDepth.from_dense(img.astype(np.float32) / 256.0)


def read_depth_npy(path: str | Path) -> SparseDepth:
    """Synthetic dense ground truth (.npy (H, W) float, metres, 0/NaN = none) -> SparseDepth."""
    from ..inputs import load_array

    path = Path(path)
    arr = load_array(path, "dense ground truth")
    arr = np.squeeze(arr)
    if arr.ndim != 2:
        raise UserError(f"dense ground truth must be (H, W), got shape {arr.shape}", path)
    return SparseDepth.from_dense(arr)


def _pixel_winners(u: np.ndarray, v: np.ndarray, value: np.ndarray, shape: tuple[int, int],
                   index_offset: int) -> tuple[np.ndarray, np.ndarray]:
    """The points that ``_to_pixels`` keeps: (ids (K,) into the inputs, flat pixels (K,)).

    ``u``, ``v``, ``value`` (N,); a pixel keeps its smallest value (negative counted as 0, as in
    Monodepth2), and only when it is positive.
    """
    h, w = shape
    with np.errstate(invalid="ignore"):
        ui = np.round(u) + index_offset
        vi = np.round(v) + index_offset
        ok = (ui >= 0) & (vi >= 0) & (ui < w) & (vi < h)
    ids = np.flatnonzero(ok)
    flat = vi[ok].astype(np.int64) * w + ui[ok].astype(np.int64)
    val = np.maximum(np.asarray(value, np.float64)[ok], 0.0)
    order = np.lexsort((val, flat))  # by pixel, nearest first
    flat, val, ids = flat[order], val[order], ids[order]
    first = np.ones(flat.shape, bool)
    first[1:] = flat[1:] != flat[:-1]
    pos = first & (val > 0)
    return ids[pos], flat[pos]


def _in_window(flat: np.ndarray, shape: tuple[int, int], window: tuple[int, int, int, int] | None) -> np.ndarray:
    """(K,) bool: flat pixels of an (H, W) image inside ``window`` (row0, row1, col0, col1), all when None."""
    if window is None:
        return np.ones(flat.shape, bool)
    r, c = flat // shape[1], flat % shape[1]
    return (r >= window[0]) & (r < window[1]) & (c >= window[2]) & (c < window[3])


def shared_gt(velo: np.ndarray, cam_from_velo: np.ndarray, camera, p_velo2im: np.ndarray,
              rect_shape: tuple[int, int], index_offset: int = 0, crop: str | None = None,
              min_depth: float = 1e-3, max_depth: float = 80.0) -> tuple[SparseDepth, SparseDepth]:
    """The LiDAR points that both the raw and the rectified camera see, as one map per camera.

    ``velo`` (N, 4) or (N, 3); ``cam_from_velo`` (4, 4) LiDAR -> raw camera and ``camera`` (any
    non-wide ``Camera`` at its native size); ``p_velo2im`` (3, 4) and ``rect_shape`` (H, W) of the
    rectified camera. A point is kept when it is its pixel's nearest in *both* images
    (``index_offset`` as ``raw_gt``), inside both images' evaluation windows (``crop``: ``"garg"`` or
    None) and inside (min_depth, max_depth) in both cameras. Values are camera z in each camera's own
    frame. Returns (raw map at (camera.height, camera.width), rectified map at ``rect_shape``), which
    hold the same physical points; score them with ``Protocol(crop=None)`` (the crop is applied here).
    """
    pts = np.asarray(velo)[:, :3].astype(np.float64)
    t = np.asarray(cam_from_velo, np.float64)
    xyz = pts @ t[:3, :3].T + t[:3, 3]
    n = len(pts)
    raw_ok = xyz[:, 2] > 0
    uv = np.full((n, 2), np.nan)
    uv_ok, valid = camera.project(xyz[raw_ok])
    sub = np.flatnonzero(raw_ok)
    uv[sub[valid]] = uv_ok[valid]
    raw_z = np.where(np.isfinite(uv[:, 0]), xyz[:, 2], -1.0)
    raw_shape = (camera.height, camera.width)
    ids_a, flat_a = _pixel_winners(uv[:, 0], uv[:, 1], raw_z, raw_shape, index_offset)

    u, v, den, _x, keep = _rect_project(pts, p_velo2im)
    kept = np.flatnonzero(keep)
    ids_b, flat_b = _pixel_winners(u, v, den, rect_shape, index_offset)
    ids_b = kept[ids_b]
    rect_z = np.full(n, -1.0)
    rect_z[kept] = den

    def window(shape):
        return crop_bounds(shape) if crop == "garg" else None

    sel_a = _in_window(flat_a, raw_shape, window(raw_shape))
    sel_b = _in_window(flat_b, rect_shape, window(rect_shape))
    pix_a = dict(zip(ids_a[sel_a].tolist(), flat_a[sel_a].tolist(), strict=True))
    pix_b = dict(zip(ids_b[sel_b].tolist(), flat_b[sel_b].tolist(), strict=True))
    both = np.array(sorted(set(pix_a) & set(pix_b)), np.int64)
    if both.size:
        za, zb = raw_z[both], rect_z[both]
        both = both[(za > min_depth) & (za < max_depth) & (zb > min_depth) & (zb < max_depth)]

    def as_map(pix: dict, z: np.ndarray, shape) -> SparseDepth:
        flat = np.array([pix[i] for i in both.tolist()], np.int64)
        order = np.argsort(flat)
        return SparseDepth(shape, flat[order], z[both][order].astype(np.float32))

    return as_map(pix_a, raw_z, raw_shape), as_map(pix_b, rect_z, rect_shape)
