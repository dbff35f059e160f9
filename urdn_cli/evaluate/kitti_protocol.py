"""KITTI's two ground truths and Garg's crop for raw cameras, distorted or fisheye. Each is defined
through the rectified camera it is published in.

* **Improved ground truth for a raw camera**, ``improved_raw_gt``. KITTI's annotated depth,
  ``proj_depth/groundtruth``, is a map of the *rectified* camera. Pixel ``(c, r)`` holds the z of a
  point in that camera's frame: ``P_rect · (X_r, 1) = z · (u, v, 1)``. With ``P_rect = [M | p₄]``, each
  pixel is lifted to its 3-D point ``X_r = M⁻¹ (z·(u, v, 1) − p₄)``. The point is taken back to the
  LiDAR frame by ``inv(R_rect_00 · velo_to_cam)``. It is then projected like a LiDAR scan by
  ``groundtruth.raw_gt``: camera xx from camera 00, through the raw lens. So a raw model is scored
  on the same points as a rectified one.
* **Garg's crop for a raw camera**, ``garg_ray_window``. It is the raw pixels whose rays fall inside
  the rectified camera's Garg crop. A ray is turned into the rectified frame by ``R_rect_00 · R_xx⁻¹``
  and projected with ``M``. Rays behind the rectified camera are outside. Garg's fractions applied to
  the 1392×512 raw frame would cut another part of the scene than every published number does.
* **One pixel convention per protocol**, ``index_offset`` and ``groundtruth.ROUNDING``. A pixel index
  is ``round(coordinate) + offset``. So a lifted pixel's coordinate is ``index − offset``. Rectified
  LiDAR maps keep Monodepth2's ``round(u) − 1``, called ``kitti``. That is how its published
  ``gt_depths.npz`` were made, and numbers compare only on the same maps. A raw camera is scored in
  urdn's own convention, ``round(u)``, called ``centre``. urdn's KITTI reader takes ``K_xx`` and
  ``P_rect_xx`` as they are, with no origin shift: see docs/design.md, Conventions. So the network's
  pixel ``(c, r)`` is the ray of coordinate ``(c, r)``. A point projected at u belongs to pixel
  ``round(u)``. One evaluation uses the same offset to lift, to project and to crop.

Masks, ``MASKS``:

- ``garg``: ``min < gt < max`` inside the Garg crop. It is Monodepth2's mask for ``eigen``.
- ``positive``: every ``gt > 0``. It is Monodepth2's mask for every other split, ``eigen_benchmark``
  included. Nothing at or beyond 80 m is dropped. Predictions are still clamped to ``[min, max]``.
- ``range``: ``min < gt < max``, no crop. It is urdn's mask for WoodScape and fisheye lenses.
"""

from __future__ import annotations

import numpy as np

from .groundtruth import SparseDepth, raw_gt

MASKS = ("garg", "positive", "range")


def default_mask(layout: str, source: str, fisheye: bool) -> str:
    """The mask of an evaluation when none is asked for.

    It is ``positive`` for the improved ground truth of a layout with rectified frames: KITTI's, as in
    Monodepth2's ``eigen_benchmark``. It is ``range`` for fisheye lenses and for layouts without rectified
    frames, such as WoodScape. Else it is ``garg``.
    """
    from ..data.layouts import get_layout

    rectified = get_layout(layout).rectified
    if rectified and source == "improved":
        return "positive"
    if not rectified or fisheye:
        return "range"
    return "garg"


def lift_rectified(gt: SparseDepth, p_rect: np.ndarray, index_offset: int) -> np.ndarray:
    """``(M, 3)`` float64 points ``X_r`` of every pixel of a rectified depth map ``gt``.

    ``X_r`` is in the rectified camera-00 frame, ``R_rect_00 · X_00``. It solves
    ``P_rect · (X_r, 1) = z · (u, v, 1)``. Here ``(u, v)`` is ``(col, row) − index_offset`` and z is the
    map's value. ``p_rect`` is ``(3, 4)``.
    """
    p = np.asarray(p_rect, np.float64).reshape(3, 4)
    z = gt.value.astype(np.float64)
    u = gt.cols.astype(np.float64) - index_offset
    v = gt.rows.astype(np.float64) - index_offset
    rhs = np.stack([u * z, v * z, z], 1) - p[:, 3]
    return np.linalg.solve(p[:, :3], rhs.T).T


def rectified_to_velo(points: np.ndarray, r_rect: np.ndarray, cam_from_velo: np.ndarray) -> np.ndarray:
    """``(M, 3)`` rectified camera-00 points -> ``(M, 3)`` LiDAR-frame points, by ``inv(R_rect_00 · velo_to_cam)``.

    ``r_rect`` is R_rect_00, ``(3, 3)``. ``cam_from_velo`` is ``(4, 4)``, LiDAR -> camera 00.
    """
    t = np.eye(4)
    t[:3, :3] = np.asarray(r_rect, np.float64).reshape(3, 3)
    t = t @ np.asarray(cam_from_velo, np.float64)
    inv = np.linalg.inv(t)
    return np.asarray(points, np.float64) @ inv[:3, :3].T + inv[:3, 3]


def improved_raw_gt(gt: SparseDepth, p_rect: np.ndarray, r_rect: np.ndarray, cam_from_velo: np.ndarray,
                    raw_extrinsic: np.ndarray, camera, value: str = "depth", index_offset: int = 0) -> SparseDepth:
    """KITTI's improved ground truth ``gt``, a rectified map, as a map of the raw ``camera``.

    Every pixel is lifted by ``lift_rectified`` and taken to the LiDAR frame. It is then projected as
    ``groundtruth.raw_gt`` projects a scan, keeping the nearest point per pixel. ``raw_extrinsic`` is
    ``(4, 4)``, LiDAR -> raw camera. ``value`` is depth or distance. ``p_rect`` is the map camera's
    ``(3, 4)``. ``r_rect`` is ``(3, 3)`` and ``cam_from_velo`` ``(4, 4)``.
    """
    pts = rectified_to_velo(lift_rectified(gt, p_rect, index_offset), r_rect, cam_from_velo)
    return raw_gt(pts, raw_extrinsic, camera, value, index_offset)


def garg_ray_window(camera, rect_from_cam: np.ndarray, p_rect: np.ndarray, rect_shape: tuple[int, int],
                    index_offset: int = 0) -> np.ndarray:
    """``(H, W)`` bool over the raw ``camera``'s pixels: True where the pixel's ray falls inside the
    rectified camera's Garg crop, ``protocol.crop_bounds(rect_shape)``.

    ``rect_from_cam`` is ``(3, 3)``. It turns a ray of the raw camera into the rectified camera-00 frame,
    ``R_rect_00 · R_cam_from_00ᵀ``. ``p_rect`` is ``(3, 4)`` and projects the ray's direction only,
    through ``P_rect[:, :3]``. In both images a pixel is at coordinate ``index − index_offset``.
    """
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
    """``(3, 3)`` rotation of the raw camera's rays into the rectified camera-00 frame: ``R_rect_00 · R_cam_from_00ᵀ``.

    Camera-from-00 is ``raw_extrinsic · inv(cam_from_velo)``. Both are ``(4, 4)``: LiDAR -> raw camera,
    and LiDAR -> camera 00.
    """
    t = np.asarray(raw_extrinsic, np.float64) @ np.linalg.inv(np.asarray(cam_from_velo, np.float64))
    return np.asarray(r_rect, np.float64).reshape(3, 3) @ t[:3, :3].T
