"""KITTI's two ground truths and Garg's crop for raw (distorted or fisheye) cameras, defined through the
rectified camera they are published in.

* **Improved ground truth for a raw camera** (``improved_raw_gt``). KITTI's annotated depth
  (``proj_depth/groundtruth``) is a map of the *rectified* camera: pixel (c, r) holds the z of a
  point in that camera's frame, ``P_rect · (X_r, 1) = z · (u, v, 1)``. Each pixel is lifted to its
  3-D point ``X_r = M⁻¹ (z·(u, v, 1) − p₄)`` (``P_rect = [M | p₄]``), taken back to the LiDAR frame
  (``inv(R_rect_00 · velo_to_cam)``) and projected like a LiDAR scan (``groundtruth.raw_gt``: camera
  xx from camera 00, the raw lens): a raw model is scored on the same points as a rectified one.
* **Garg's crop for a raw camera** (``garg_ray_window``): the raw pixels whose rays fall inside the
  rectified camera's Garg crop (a ray is turned into the rectified frame by ``R_rect_00 · R_xx⁻¹``
  and projected with ``M``; rays behind the rectified camera are outside). Garg's fractions applied to
  the 1392×512 raw frame would cut another part of the scene than in every published number.
* **One pixel convention per protocol** (``index_offset``, ``groundtruth.ROUNDING``): pixel index =
  round(coordinate) + offset, and so coordinate = index − offset when a pixel is lifted. Rectified
  LiDAR maps keep Monodepth2's ``round(u) − 1`` (``kitti``): that is how its published
  ``gt_depths.npz`` were made, and numbers are comparable only on the same maps. A raw camera is
  scored in urdn's own convention, ``round(u)`` (``centre``): urdn's KITTI reader takes
  ``K_xx``/``P_rect_xx`` as they are (no origin shift, docs/design.md Conventions), so the network's
  pixel (c, r) is the ray of coordinate (c, r), and a point projected at u belongs to pixel round(u).
  The same offset is used for lifting, projecting and the crop of one evaluation.

Masks (``MASKS``): ``garg`` (min < gt < max inside the Garg crop: Monodepth2's ``eigen``), ``positive``
(every gt > 0: Monodepth2's mask for every other split, ``eigen_benchmark`` included; nothing at or
beyond 80 m is dropped, predictions are still clamped to [min, max]) and ``range`` (min < gt < max,
no crop: urdn's for WoodScape and fisheye lenses).
"""

from __future__ import annotations

import numpy as np

from .groundtruth import SparseDepth, raw_gt

MASKS = ("garg", "positive", "range")


def default_mask(layout: str, source: str, fisheye: bool) -> str:
    """The mask of an evaluation when none is asked for: ``positive`` for the improved ground truth of
    a layout with rectified frames (KITTI's, Monodepth2's ``eigen_benchmark``), ``range`` for fisheye
    lenses and layouts without rectified frames (WoodScape), else ``garg``."""
    from ..data.layouts import get_layout

    rectified = get_layout(layout).rectified
    if rectified and source == "improved":
        return "positive"
    if not rectified or fisheye:
        return "range"
    return "garg"


def lift_rectified(gt: SparseDepth, p_rect: np.ndarray, index_offset: int) -> np.ndarray:
    """(M, 3) float64 points ``X_r`` (rectified camera-00 frame, ``R_rect_00 · X_00``) of every pixel of
    a rectified depth map ``gt``: ``P_rect · (X_r, 1) = z · (u, v, 1)`` with (u, v) = (col, row) −
    ``index_offset`` and z the map's value. ``p_rect`` (3, 4)."""
    p = np.asarray(p_rect, np.float64).reshape(3, 4)
    z = gt.value.astype(np.float64)
    u = gt.cols.astype(np.float64) - index_offset
    v = gt.rows.astype(np.float64) - index_offset
    rhs = np.stack([u * z, v * z, z], 1) - p[:, 3]
    return np.linalg.solve(p[:, :3], rhs.T).T


def rectified_to_velo(points: np.ndarray, r_rect: np.ndarray, cam_from_velo: np.ndarray) -> np.ndarray:
    """(M, 3) rectified camera-00 points -> (M, 3) LiDAR-frame points: ``inv(R_rect_00 · velo_to_cam)``.
    ``r_rect`` (3, 3) R_rect_00, ``cam_from_velo`` (4, 4) LiDAR -> camera 00."""
    t = np.eye(4)
    t[:3, :3] = np.asarray(r_rect, np.float64).reshape(3, 3)
    t = t @ np.asarray(cam_from_velo, np.float64)
    inv = np.linalg.inv(t)
    return np.asarray(points, np.float64) @ inv[:3, :3].T + inv[:3, 3]


def improved_raw_gt(gt: SparseDepth, p_rect: np.ndarray, r_rect: np.ndarray, cam_from_velo: np.ndarray,
                    raw_extrinsic: np.ndarray, camera, value: str = "depth", index_offset: int = 0) -> SparseDepth:
    """KITTI's improved (rectified) ground truth ``gt`` as a map of the raw ``camera``: every pixel lifted
    (``lift_rectified``), taken to the LiDAR frame and projected as ``groundtruth.raw_gt`` projects a
    scan (``raw_extrinsic`` (4, 4) LiDAR -> raw camera; ``value`` depth or distance; nearest per
    pixel). ``p_rect`` (3, 4) of the map's camera, ``r_rect`` (3, 3), ``cam_from_velo`` (4, 4)."""
    pts = rectified_to_velo(lift_rectified(gt, p_rect, index_offset), r_rect, cam_from_velo)
    return raw_gt(pts, raw_extrinsic, camera, value, index_offset)


def garg_ray_window(camera, rect_from_cam: np.ndarray, p_rect: np.ndarray, rect_shape: tuple[int, int],
                    index_offset: int = 0) -> np.ndarray:
    """(H, W) bool over the raw ``camera``'s pixels: True where the pixel's ray falls inside the rectified
    camera's Garg crop (``protocol.crop_bounds(rect_shape)``).

    ``rect_from_cam`` (3, 3) turns a ray of the raw camera into the rectified camera-00 frame
    (``R_rect_00 · R_cam_from_00ᵀ``); ``p_rect`` (3, 4) projects it (its direction only, through
    ``P_rect[:, :3]``); pixels are at coordinate index − ``index_offset`` in both images."""
    from .protocol import crop_bounds

    grid = camera.pixel_grid() - index_offset
    rays, valid = camera.unproject(grid)
    d = rays.reshape(-1, 3).astype(np.float64) @ np.asarray(rect_from_cam, np.float64).T
    h = d @ np.asarray(p_rect, np.float64).reshape(3, 4)[:, :3].T
    ahead = valid.reshape(-1) & (d[:, 2] > 0) & (h[:, 2] > 0)
    with np.errstate(divide="ignore", invalid="ignore"):
        c = np.round(h[:, 0] / h[:, 2]) + index_offset
        r = np.round(h[:, 1] / h[:, 2]) + index_offset
        r0, r1, c0, c1 = crop_bounds(rect_shape)
        inside = ahead & (r >= r0) & (r < r1) & (c >= c0) & (c < c1)
    return inside.reshape(camera.height, camera.width)


def rect_from_raw(raw_extrinsic: np.ndarray, cam_from_velo: np.ndarray, r_rect: np.ndarray) -> np.ndarray:
    """(3, 3) rotation of the raw camera's rays into the rectified camera-00 frame: ``R_rect_00 ·
    R_cam_from_00ᵀ``, with camera-from-00 = ``raw_extrinsic · inv(cam_from_velo)`` (both (4, 4): LiDAR
    -> raw camera and LiDAR -> camera 00)."""
    t = np.asarray(raw_extrinsic, np.float64) @ np.linalg.inv(np.asarray(cam_from_velo, np.float64))
    return np.asarray(r_rect, np.float64).reshape(3, 3) @ t[:3, :3].T
