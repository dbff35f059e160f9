"""Resampling an image from one camera to another that shares its optical centre (rectification).

urdn never rectifies for training; this module exists to measure what rectification costs: the share
of a raw camera's field of view that a rectified image crops away, and rectification by a nominal
calibration that no longer matches the lens (the deployment experiment).
"""

from __future__ import annotations

import numpy as np

from .cameras import Camera


def rotation_between(src: Camera, dst: Camera) -> np.ndarray:
    """R_dst_from_src (3, 3) from both cameras' extrinsics (``T_ref_from_cam`` to one reference).

    Identity when either camera has no extrinsics. Translations are ignored: rays are directions.
    """
    if not src.extrinsics or not dst.extrinsics:
        return np.eye(3)
    T_ref_src = np.asarray(src.extrinsics["T_ref_from_cam"], dtype=np.float64)
    T_ref_dst = np.asarray(dst.extrinsics["T_ref_from_cam"], dtype=np.float64)
    return T_ref_dst[:3, :3].T @ T_ref_src[:3, :3]


def remap_grid(src: Camera, dst: Camera, R_dst_from_src: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
    """For every pixel of ``dst``, where to sample ``src``: map (H_dst, W_dst, 2) float32, valid (H_dst, W_dst).

    valid = the dst pixel has a ray ∧ src can project it ∧ it lands inside src's image.
    """
    R = np.eye(3) if R_dst_from_src is None else np.asarray(R_dst_from_src, dtype=np.float64)
    rays, valid = dst.unproject(dst.pixel_grid())
    uv, pvalid = src.project(rays @ R)  # X_src = R^T X_dst, row-vector form
    return uv.astype(np.float32), valid & pvalid & _inside(uv, src.width, src.height)


def fov_share_kept(raw: Camera, rectified: Camera, R_rect_from_raw: np.ndarray | None = None) -> float:
    """Fraction of the raw image's pixels whose ray the rectified image still sees (0..1).

    One minus this is the share of the raw field of view that rectification crops away.
    """
    R = np.eye(3) if R_rect_from_raw is None else np.asarray(R_rect_from_raw, dtype=np.float64)
    rays, valid = raw.unproject(raw.pixel_grid())
    uv, pvalid = rectified.project(rays @ R.T)
    inside = _inside(uv, rectified.width, rectified.height)
    return float((valid & pvalid & inside).sum() / max(valid.sum(), 1))


def _inside(uv: np.ndarray, width: int, height: int) -> np.ndarray:
    """Pixels (..., 2) inside a width×height image (pixel centres at integers) -> (...) bool."""
    return (uv[..., 0] > -0.5) & (uv[..., 0] < width - 0.5) & (uv[..., 1] > -0.5) & (uv[..., 1] < height - 0.5)
