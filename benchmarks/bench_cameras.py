"""Unprojection speed of the camera core against the usual baselines, as ratios in one process.

1. KITTI raw camera 02 (brown_conrady, 1392×512): every pixel, urdn ``unproject`` (to 1e-9 px)
   versus ``cv2.undistortPoints`` with criteria (COUNT+EPS, 100, 1e-12) on the same grid.
2. WoodScape FV (polynomial, 1280×966): every pixel, urdn versus per-pixel ``np.roots`` of
   k4θ⁴ + k3θ³ + k2θ² + k1θ − ρ as WoodScape's own scripts do. np.roots over 1.2 M pixels takes
   minutes, so it is timed on a random subset and extrapolated per pixel (stated in the output).

Run: ``python benchmarks/bench_cameras.py``.
"""

from __future__ import annotations

import time

import cv2
import numpy as np
from lenses import KITTI02, WOODSCAPE_FV

from urdn_cli.cameras import create


def best_of(fn, repeat: int = 5) -> float:
    times = []
    for _ in range(repeat):
        t = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t)
    return min(times)


def kitti() -> tuple[float, float, float]:
    cam = create("brown_conrady", 1392, 512, **KITTI02)
    grid = cam.pixel_grid().reshape(-1, 2)
    p = cam.params
    K = np.array([[p["fx"], 0, p["cx"]], [0, p["fy"], p["cy"]], [0, 0, 1]])
    D = np.array([p["k1"], p["k2"], p["p1"], p["p2"], p["k3"]])
    crit = (cv2.TERM_CRITERIA_COUNT + cv2.TERM_CRITERIA_EPS, 100, 1e-12)
    pts = grid.reshape(-1, 1, 2)
    t_cv = best_of(lambda: cv2.undistortPoints(pts, K, D, criteria=crit))
    t_us = best_of(lambda: cam.unproject(grid))
    und = cv2.undistortPoints(pts, K, D, criteria=crit).reshape(-1, 2)
    X = np.concatenate([und, np.ones((len(und), 1))], 1)
    err_cv = np.abs(cam.project(X)[0] - grid).max()
    rays, valid = cam.unproject(grid)
    err_us = np.abs(cam.project(rays)[0] - grid)[valid].max()
    print(f"KITTI 02 1392x512 ({len(grid)} px): cv2.undistortPoints {t_cv * 1e3:.1f} ms (max err {err_cv:.1e} px), "
          f"urdn {t_us * 1e3:.1f} ms (max err {err_us:.1e} px, valid {valid.mean():.4f})")
    return t_cv, t_us, t_cv / t_us


def woodscape(subset: int = 4000) -> tuple[float, float, float]:
    cam = create("polynomial", 1280, 966, **WOODSCAPE_FV)
    grid = cam.pixel_grid().reshape(-1, 2)
    p = cam.params
    rng = np.random.default_rng(0)
    sel = grid[rng.choice(len(grid), subset, replace=False)]

    def roots_inverse(uv: np.ndarray) -> np.ndarray:
        out = np.empty(len(uv))
        for i, (u, v) in enumerate(uv):
            rho = np.hypot(u - p["cx"], (v - p["cy"]) / p["aspect_ratio"])
            r = np.roots([p["k4"], p["k3"], p["k2"], p["k1"], -rho])
            r = r.real[(np.abs(r.imag) < 1e-9) & (r.real >= 0)]
            out[i] = r.min() if len(r) else np.nan
        return out

    t_roots = best_of(lambda: roots_inverse(sel), repeat=2) / subset * len(grid)
    t_us = best_of(lambda: cam.unproject(grid))
    theta_ref = roots_inverse(sel)
    rays, _ = cam.unproject(sel)
    theta_us = np.arccos(np.clip(rays[:, 2], -1, 1))
    rays_all, valid = cam.unproject(grid)
    err_us = np.abs(cam.project(rays_all)[0] - grid)[valid].max()
    print(f"WoodScape FV 1280x966 ({len(grid)} px): per-pixel np.roots {t_roots:.1f} s (extrapolated from "
          f"{subset} px), urdn {t_us * 1e3:.1f} ms (max err {err_us:.1e} px); "
          f"max |θ_urdn − θ_roots| {np.nanmax(np.abs(theta_us - theta_ref)):.1e} rad")
    return t_roots, t_us, t_roots / t_us


if __name__ == "__main__":
    _, _, r1 = kitti()
    _, _, r2 = woodscape()
    print(f"ratio vs cv2.undistortPoints: {r1:.1f}x (target >= 4x)")
    print(f"ratio vs per-pixel np.roots: {r2:.0f}x (target >= 200x)")
