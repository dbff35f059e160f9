"""Monodepth2's evaluate_depth protocol on one image at a time.

For every image: resize the prediction to the ground truth's size (``cv2.resize``, bilinear, in
float32); for disparity input take ``1 / disparity`` after resizing; mask ``min < gt < max``,
intersected with the Garg crop (Monodepth2's ``eigen``; for a raw camera the pixels whose rays fall
in the rectified crop, ``crop = "garg_rays"`` with the window given per image), or ``gt > 0``
(``gt_mask = "positive"``: Monodepth2's mask for ``eigen_benchmark``); optionally scale by
``median(gt) / median(pred)`` (per image); clamp the prediction to [min, max]; metrics of the
image. The dataset's numbers are the mean over images (``metrics.mean_errors``).
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass

import numpy as np

from .metrics import compute_errors
from .sparse import SparseDepth

GARG_CROP = (0.40810811, 0.99189189, 0.03594771, 0.96405229)
"""Garg et al. crop as fractions: rows top, bottom; columns left, right."""


@dataclass(frozen=True)
class Protocol:
    """How predictions are compared with ground truth."""

    min_depth: float = 1e-3
    max_depth: float = 80.0
    crop: str | None = "garg"  # "garg", "garg_rays" (a window per image, kitti_protocol.garg_ray_window) or None
    gt_mask: str = "range"  # "range": min_depth < gt < max_depth; "positive": gt > 0 (Monodepth2's non-eigen splits)
    median_scaling: bool = False
    kind: str = "depth"  # what the prediction arrays hold: "depth" or "disparity"
    scale_factor: float = 1.0  # Monodepth2's --pred_depth_scale_factor, applied before median scaling

    def __post_init__(self) -> None:
        if not 0 < self.min_depth < self.max_depth:
            raise ValueError(f"need 0 < min_depth < max_depth, got {self.min_depth}, {self.max_depth}")
        if self.crop not in (None, "garg", "garg_rays"):
            raise ValueError(f"crop must be 'garg', 'garg_rays' or None, got {self.crop!r}")
        if self.gt_mask not in ("range", "positive"):
            raise ValueError(f"gt_mask must be 'range' or 'positive', got {self.gt_mask!r}")
        if self.kind not in ("depth", "disparity"):
            raise ValueError(f"kind must be 'depth' or 'disparity', got {self.kind!r}")

    def to_dict(self) -> dict:
        return asdict(self)


def crop_bounds(shape: tuple[int, int]) -> tuple[int, int, int, int]:
    """Garg crop of an (H, W) image as Monodepth2 computes it: (row0, row1, col0, col1), int32-truncated."""
    h, w = shape
    b = np.array([GARG_CROP[0] * h, GARG_CROP[1] * h, GARG_CROP[2] * w, GARG_CROP[3] * w]).astype(np.int32)
    return int(b[0]), int(b[1]), int(b[2]), int(b[3])


@dataclass
class ImageResult:
    """One image's outcome: ``errors`` (metric -> value), ``ratio`` (median scale, 1 when off),
    ``n_pixels``; ``gt`` and ``pred`` (M,) the compared values; ``index`` (M,) their flat pixels."""

    errors: dict[str, float]
    ratio: float
    n_pixels: int
    gt: np.ndarray
    pred: np.ndarray
    index: np.ndarray
    clamped_low: int = 0  # predictions below min_depth (zero, negative) before the clamp


def resize_prediction(pred: np.ndarray, shape: tuple[int, int]) -> np.ndarray:
    """(h, w) -> (H, W) float32 with cv2.resize (bilinear), as Monodepth2."""
    import cv2

    pred = np.ascontiguousarray(pred, dtype=np.float32)
    if pred.shape == tuple(shape):
        return pred
    return cv2.resize(pred, (int(shape[1]), int(shape[0])))


def evaluate_image(gt: SparseDepth, pred: np.ndarray, protocol: Protocol,
                   window: np.ndarray | None = None) -> ImageResult:
    """Monodepth2's loop body. ``gt`` at (H, W); ``pred`` (h, w) depth or disparity (protocol.kind);
    ``window`` (H, W) bool, the crop of ``protocol.crop == "garg_rays"``.

    Raises ValueError when no ground-truth pixel survives the mask.
    """
    h, w = gt.shape
    if protocol.gt_mask == "positive":
        sel = gt.value > 0
    else:
        sel = (gt.value > protocol.min_depth) & (gt.value < protocol.max_depth)
    if protocol.crop == "garg":
        r0, r1, c0, c1 = crop_bounds(gt.shape)
        rows, cols = gt.rows, gt.cols
        sel &= (rows >= r0) & (rows < r1) & (cols >= c0) & (cols < c1)
    elif protocol.crop == "garg_rays":
        if window is None or tuple(window.shape) != tuple(gt.shape):
            raise ValueError(f"the garg_rays crop needs a window of the ground truth's shape {gt.shape}")
        sel &= np.asarray(window, bool).reshape(-1)[gt.index]
    index = gt.index[sel]
    gt_v = gt.value[sel]
    if index.size == 0:
        raise ValueError("no ground-truth pixel inside the depth range and crop")
    p = resize_prediction(pred, (h, w)).reshape(-1)[index]
    if protocol.kind == "disparity":
        with np.errstate(divide="ignore"):
            p = np.float32(1.0) / p
    p = p.astype(np.float64) * protocol.scale_factor
    ratio = 1.0
    if protocol.median_scaling:
        med = float(np.median(p))
        if not (math.isfinite(med) and med > 0):
            raise ValueError(f"the median predicted depth at the ground-truth pixels is {med:g}: "
                             "median scaling is undefined for zero or negative predictions")
        ratio = float(np.median(gt_v.astype(np.float64)) / med)
        p = p * ratio
    low = int((p < protocol.min_depth).sum())
    p = np.clip(p, protocol.min_depth, protocol.max_depth)
    return ImageResult(compute_errors(gt_v, p), ratio, int(index.size), gt_v, p, index, low)
