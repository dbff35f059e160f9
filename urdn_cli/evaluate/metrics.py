"""Eigen et al. 2014 depth metrics, with Monodepth2's exact formulas.

``compute_errors(gt, pred)`` takes the valid pixels of one image as 1-D arrays, in metres, both > 0.
It returns abs_rel, sq_rel, rmse, rmse_log, a1, a2 and a3::

    thresh   = max(gt / pred, pred / gt);  a_k = mean(thresh < 1.25 ** k)
    rmse     = sqrt(mean((gt - pred) ** 2))
    rmse_log = sqrt(mean((log gt - log pred) ** 2))
    abs_rel  = mean(|gt - pred| / gt)
    sq_rel   = mean((gt - pred) ** 2 / gt)

They are computed in float64 whatever the input dtype. A dataset's score is the mean of the per-image
values, ``mean_errors``, as in Monodepth2's evaluate_depth.
"""

from __future__ import annotations

import numpy as np

METRICS: tuple[str, ...] = ("abs_rel", "sq_rel", "rmse", "rmse_log", "a1", "a2", "a3")
"""Metric names in Monodepth2's (and the paper's Table 1) column order."""

LOWER_IS_BETTER = {"abs_rel": True, "sq_rel": True, "rmse": True, "rmse_log": True,
                   "a1": False, "a2": False, "a3": False}


def compute_errors(gt: np.ndarray, pred: np.ndarray) -> dict[str, float]:
    """Metrics of one image. ``gt`` and ``pred`` are ``(N,)`` positive depths of the valid pixels.

    ValueError when the shapes differ, when N is 0, or when a ground-truth value is not positive and
    finite. A non-finite or non-positive prediction follows the formulas and gives NaN metrics, as in
    Monodepth2. So a diverged network shows up in a training log instead of stopping it. ``urdn eval``
    rejects such predictions before it evaluates.
    """
    gt = np.asarray(gt, dtype=np.float64).reshape(-1)
    pred = np.asarray(pred, dtype=np.float64).reshape(-1)
    if gt.shape != pred.shape:
        raise ValueError(f"gt and pred differ in size: {gt.size} vs {pred.size}")
    if gt.size == 0:
        raise ValueError("no valid pixels to evaluate")
    if not (np.isfinite(gt).all() and (gt > 0).all()):
        raise ValueError("ground truth must be positive and finite")
    with np.errstate(divide="ignore", invalid="ignore"):
        thresh = np.maximum(gt / pred, pred / gt)
        diff = gt - pred
        sq = diff * diff
        log_diff = np.log(gt) - np.log(pred)
    return {
        "abs_rel": float(np.mean(np.abs(diff) / gt)),
        "sq_rel": float(np.mean(sq / gt)),
        "rmse": float(np.sqrt(sq.mean())),
        "rmse_log": float(np.sqrt(np.mean(log_diff * log_diff))),
        "a1": float(np.mean(thresh < 1.25)),
        "a2": float(np.mean(thresh < 1.25**2)),
        "a3": float(np.mean(thresh < 1.25**3)),
    }


def mean_errors(per_image: list[dict[str, float]]) -> dict[str, float]:
    """The average of per-image metrics. Each image weighs the same, as in Monodepth2."""
    if not per_image:
        raise ValueError("no images to average")
    return {k: float(np.mean([e[k] for e in per_image])) for k in METRICS}


def weighted_median(values: np.ndarray, weights: np.ndarray) -> float:
    """The value at half the total weight: ``argmin_c Σ w·|v − c|``. ``(N,) × 2 -> float``."""
    order = np.argsort(values)
    cw = np.cumsum(weights[order])
    return float(values[order][np.searchsorted(cw, 0.5 * cw[-1])])


def best_constant(gts: list[np.ndarray]) -> dict:
    """The floor a model must beat: the one depth c that minimises abs_rel as Monodepth2 averages it.

    Monodepth2 averages per image, then over images. ``gts`` holds each image's valid ground-truth values,
    ``[(N_i,)]``. c is the median of all values weighted by ``1/(g·N_i)``. Returns ``{"value_m": c,
    "abs_rel": its abs_rel, "a1": its δ < 1.25}``. ``urdn eval`` and training's validation both report it.
    """
    gts = [np.asarray(x, dtype=np.float64) for x in gts if len(x)]
    g = np.concatenate(gts)
    c = weighted_median(g, np.concatenate([np.full(len(x), 1.0 / len(x)) for x in gts]) / g)
    abs_rel = float(np.mean([np.mean(np.abs(c - x) / x) for x in gts]))
    a1 = float(np.mean([np.mean(np.maximum(x / c, c / x) < 1.25) for x in gts]))
    return {"value_m": c, "abs_rel": abs_rel, "a1": a1}


def constant_abs_rel(value: float, gts: list[np.ndarray]) -> np.ndarray:
    """``(F,)`` abs_rel of the constant depth ``value`` on each image's valid ground truth ``gts``, ``[(N_i,)]``.

    It is the per-frame reference for a model's per-frame abs_rel. When ``value`` is ``best_constant``'s,
    the mean is ``best_constant(gts)["abs_rel"]``.
    """
    return np.array([float(np.mean(np.abs(value - np.asarray(x, dtype=np.float64)) / x)) for x in gts])
