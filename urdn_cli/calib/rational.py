"""OpenCV's rational model, ``k1 k2 p1 p2 k3 k4 k5 k6``, read by conversion to ``brown_conrady``.

``x_d = x·(1 + k1r² + k2r⁴ + k3r⁶)/(1 + k4r² + k5r⁴ + k6r⁶)`` plus the tangential terms. It is OpenCV's
``CALIB_RATIONAL_MODEL``, ROS's ``rational_polynomial`` and COLMAP's ``FULL_OPENCV``. urdn has no
rational model. So the reader fits a Brown-Conrady camera to it over the whole image. The rays are
those of a ``GRID``-column grid plus the image border. They come from ``cv2.undistortPoints`` with
200 iterations, certified by ``cv2.projectPoints`` to 1e-6 px. The reader returns that camera with a
``fit`` block: the source's coefficients and the residuals of the written model against the
rational one. The rms is over the uniform grid, the max over grid and border. When
k4 = k5 = k6 = 0 the file is Brown-Conrady exactly, and no fit is made: ``plain_brown_conrady``.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from ..cameras import Camera
from ..errors import UserError

GRID = 32
RATIONAL = ("k1", "k2", "p1", "p2", "k3", "k4", "k5", "k6")


def _K(f: dict) -> np.ndarray:
    return np.array([[f["fx"], 0.0, f["cx"]], [0.0, f["fy"], f["cy"]], [0.0, 0.0, 1.0]])


def to_brown_conrady(f: dict, D: np.ndarray, width: int, height: int, path: Path | str | None, *,
                     name: str, source: dict, extrinsics: dict | None = None) -> Camera:
    """A ``brown_conrady`` camera fitted to the rational camera, or the exact one when k4..k6 are zero.

    ``f`` is fx fy cx cy. ``D`` ``(8,)`` is in OpenCV's order. UserError if the rational camera's image
    cannot be covered.
    """
    import cv2

    from ..cameras import MODELS
    from .fit import sample_grid, solve, summarise

    D = np.asarray(D, dtype=np.float64).reshape(-1)
    bc = {"k1": D[0], "k2": D[1], "p1": D[2], "p2": D[3], "k3": D[4]}
    if not D[5:8].any():
        try:
            return Camera("brown_conrady", {**f, **bc}, width, height, name=name, source=source,
                          extrinsics=extrinsics)
        except ValueError as e:
            raise UserError(str(e), path) from None
    try:
        probe = Camera("rectilinear", f, width, height)
    except ValueError as e:
        raise UserError(str(e), path) from None
    uv, _, regular = sample_grid(probe, GRID, with_regular=True)
    K = _K(f)
    crit = (cv2.TERM_CRITERIA_COUNT + cv2.TERM_CRITERIA_EPS, 200, 1e-15)
    try:
        xy = cv2.undistortPoints(uv.reshape(-1, 1, 2), K, D, criteria=crit).reshape(-1, 2)
        rays = np.concatenate([xy, np.ones((len(xy), 1))], 1)
        back, _ = cv2.projectPoints(rays.reshape(-1, 1, 3), np.zeros(3), np.zeros(3), K, D)
    except (cv2.error, SystemError) as e:
        raise UserError(f"OpenCV could not evaluate the rational model: {str(e).splitlines()[-1][:80]}", path) \
            from None
    ok = np.isfinite(xy).all(1) & (np.linalg.norm(back.reshape(-1, 2) - uv, axis=1) < 1e-6)
    if ok[regular].mean() < 0.5:
        raise UserError("the rational distortion (k4 k5 k6) folds inside the image: it cannot be converted", path)
    rays = rays / np.linalg.norm(rays, axis=1, keepdims=True)
    x0s = MODELS["brown_conrady"].initial_guesses((f["fx"], f["fy"]), (f["cx"], f["cy"]), rays[ok], uv[ok])[1:]
    x0s.append(np.array([f["fx"], f["fy"], f["cx"], f["cy"], D[0], D[1], D[2], D[3], D[4]]))
    x, _ = solve("brown_conrady", rays[ok], uv[ok], x0s, max_nfev=100)
    params = dict(zip(("fx", "fy", "cx", "cy", "k1", "k2", "p1", "p2", "k3"), (float(v) for v in x), strict=True))
    try:
        cam = Camera("brown_conrady", params, width, height)
    except ValueError as e:
        raise UserError(f"the Brown-Conrady fit to the rational model is not a valid camera: {e}", path) from None
    proj, pv = cam.project(rays)
    res = np.where(ok & pv, np.linalg.norm(proj - uv, axis=1), np.nan)
    grid_stats = summarise(np.where(regular, res, np.nan)[regular])
    border = res[~regular]
    fit = {"source_model": "opencv_rational",
           "origin": {"model": "opencv_rational",
                      "params": {**{k: float(v) for k, v in f.items()},
                                 **dict(zip(RATIONAL, map(float, D[:8]), strict=True))}},
           "grid": [GRID, max(int(round(GRID * height / width)), 2)], "n_points": int(ok.sum()),
           "rms_px": grid_stats["rms_px"], "p99_px": grid_stats["p99_px"], "max_px": grid_stats["max_px"],
           "border_max_px": float(np.nanmax(border)) if np.isfinite(border).any() else math.nan,
           "coverage": grid_stats["coverage"],
           "note": "urdn has no rational model: this Brown-Conrady camera was fitted to it"}
    return Camera("brown_conrady", params, width, height, name=name, source=source, extrinsics=extrinsics, fit=fit)
