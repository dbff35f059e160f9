"""Baking speed of ``urdn_cli.lut.bake`` against the usual baselines, as ratios in one process.

1. KITTI raw camera 02 (brown_conrady) at 1392×512: the whole 4-scale bake (coarse to fine: a full
   float64 solve of the coarsest scale, then each finer scale polished from the upsampled coarser
   one; float32 storage; round trip of the stored rays) versus ``cv2.undistortPoints`` with
   criteria (COUNT+EPS, 100, 1e-12) on scale 0 alone. Target: ≥ 4×.
2. WoodScape FV (polynomial) at 1280×966: the whole bake (2 scales: 966 = 2·483 allows no more)
   versus per-pixel ``np.roots`` of k4θ⁴ + k3θ³ + k2θ² + k1θ − ρ over the same pixels. np.roots on
   1.5 M pixels takes minutes, so it is timed on a random subset and extrapolated per pixel (said in
   the output). Target: ≥ 200×.

Timings are the best of a few runs (the machine is shared); besides wall-clock ratios, CPU-time
ratios (``time.process_time``, all threads summed) are printed, which stay meaningful when other jobs
load the machine. ``--threads N`` sets torch's intra-op threads (cv2.undistortPoints and np.roots are
single-threaded). Also printed: the time to save the table (HDF5, atomic) and the bake's round trip.
Run: ``python benchmarks/bench_lut.py [--threads 1] [--repeat 5]``.
"""

from __future__ import annotations

import tempfile
import time
from pathlib import Path

import cv2
import numpy as np
from lenses import KITTI02, WOODSCAPE_FV

from urdn_cli import lut
from urdn_cli.cameras import create

CPU: dict[str, float] = {}


def best_of(fn, repeat: int = 5, key: str | None = None) -> float:
    """Best wall-clock seconds of ``repeat`` runs; the best CPU seconds go to ``CPU[key]``."""
    walls, cpus = [], []
    for _ in range(repeat):
        t, c = time.perf_counter(), time.process_time()
        fn()
        walls.append(time.perf_counter() - t)
        cpus.append(time.process_time() - c)
    if key is not None:
        CPU[key] = min(cpus)
    return min(walls)


def interleaved(fns: dict, repeat: int) -> dict[str, float]:
    """Best wall seconds of each function, run in turn ``repeat`` times (so that a burst of load on
    the shared machine hits baseline and candidate alike); best CPU seconds go to ``CPU``."""
    best = {k: float("inf") for k in fns}
    for _ in range(repeat):
        for k, fn in fns.items():
            w = best_of(fn, 1, k + "_last")
            best[k] = min(best[k], w)
            CPU[k] = min(CPU.get(k, float("inf")), CPU[k + "_last"])
    return best


def save_time(table: lut.Lut) -> float:
    with tempfile.TemporaryDirectory() as d:
        return best_of(lambda: lut.save(table, Path(d) / "t.h5"), 3)


def kitti(repeat: int) -> float:
    cam = create("brown_conrady", 1392, 512, name="kitti_02", **KITTI02)
    p = cam.params
    K = np.array([[p["fx"], 0, p["cx"]], [0, p["fy"], p["cy"]], [0, 0, 1]])
    D = np.array([p["k1"], p["k2"], p["p1"], p["p2"], p["k3"]])
    crit = (cv2.TERM_CRITERIA_COUNT + cv2.TERM_CRITERIA_EPS, 100, 1e-12)
    pts = cam.pixel_grid().reshape(-1, 1, 2)
    t = interleaved({"cv2": lambda: cv2.undistortPoints(pts, K, D, criteria=crit),
                     "kitti": lambda: lut.bake(cam, (1392, 512), scales=4),
                     "kitti1": lambda: lut.bake(cam, (1392, 512), scales=1)}, repeat)
    t_cv, t_bake, t_one = t["cv2"], t["kitti"], t["kitti1"]
    table = lut.bake(cam, (1392, 512), scales=4)
    print(f"KITTI 02 1392x512: cv2.undistortPoints scale 0 only {t_cv * 1e3:.1f} ms; "
          f"urdn bake 4 scales {t_bake * 1e3:.1f} ms (scale 0 alone {t_one * 1e3:.1f} ms), "
          f"save {save_time(table) * 1e3:.1f} ms; round trip max {max(table.roundtrip_list):.1e} px, "
          f"valid {table.valid(0).mean():.4f}")
    ratio = t_cv / t_bake
    print(f"  ratio cv2 (1 scale) / urdn bake (4 scales) = {ratio:.2f}x wall, "
          f"{CPU['cv2'] / CPU['kitti']:.2f}x CPU time  (target >= 4x)")
    return ratio


def woodscape(repeat: int, subset: int = 2000) -> float:
    cam = create("polynomial", 1280, 966, name="woodscape_FV", **WOODSCAPE_FV)
    table = lut.bake(cam, (1280, 966), scales=2)
    n_pixels = sum(w * h for w, h in lut.scale_sizes((1280, 966), 2))
    p = cam.params
    rng = np.random.default_rng(0)
    grid = cam.pixel_grid().reshape(-1, 2)
    pick = grid[rng.choice(len(grid), subset, replace=False)]
    rho = np.hypot(pick[:, 0] - p["cx"], (pick[:, 1] - p["cy"]) / p["aspect_ratio"])
    coeffs = [p["k4"], p["k3"], p["k2"], p["k1"], 0.0]

    def roots() -> None:
        for r in rho:
            coeffs[4] = -r
            rt = np.roots(coeffs)
            rt.real[(np.abs(rt.imag) < 1e-9) & (rt.real >= 0)].min()

    t = interleaved({"roots": roots, "fv": lambda: lut.bake(cam, (1280, 966), scales=2)}, repeat)
    t_sub, t_bake = t["roots"], t["fv"]
    per_px = t_sub / subset
    t_roots = per_px * n_pixels
    print(f"WoodScape FV 1280x966: np.roots {per_px * 1e6:.1f} us/pixel (timed on {subset} random pixels, "
          f"extrapolated to the {n_pixels} pixels of both scales: {t_roots:.1f} s); "
          f"urdn bake 2 scales {t_bake * 1e3:.1f} ms, save {save_time(table) * 1e3:.1f} ms; "
          f"round trip max {max(table.roundtrip_list):.1e} px, max incidence {table.info(0).max_incidence_deg:.2f} deg")
    ratio = t_roots / t_bake
    cpu_ratio = CPU["roots"] / subset * n_pixels / CPU["fv"]
    print(f"  ratio np.roots (extrapolated) / urdn bake = {ratio:.0f}x wall, {cpu_ratio:.0f}x CPU time"
          "  (target >= 200x)")
    return ratio


if __name__ == "__main__":
    import argparse

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=5)
    ap.add_argument("--threads", type=int, default=None, help="torch intra-op threads (default: torch's)")
    args = ap.parse_args()
    import torch

    if args.threads:
        torch.set_num_threads(args.threads)
    print(f"torch threads: {torch.get_num_threads()}")
    kitti(args.repeat)
    woodscape(args.repeat)
