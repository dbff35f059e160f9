"""Eigen-split evaluation from raw velodyne scans: urdn against Monodepth2's two-step method, in one run.

A synthetic KITTI raw layout with the real 2011_09_26 calibration holds N (default 697, the Eigen
test split's size) HDL-64-like scans of ~121k points each (64 beams × 1900 azimuths), and
predictions at 640×192 are disparities of a street. Timed, on the same files:

1. Monodepth2 (baseline): ``export_gt_depth.py`` (``generate_depth_map`` per scan: calibration
   parsed per scan, projection, ``Counter`` duplicate loop, float32 dense maps), then
   ``evaluate_depth.py``'s loop (dense masks, median scaling). Transcribed from the published code
   in ``tests/evaluate/monodepth2_reference.py``.
2. urdn, cold: ``urdn_cli.evaluate.evaluate`` (what ``urdn eval`` runs): vectorised projection to
   sparse maps, sparse protocol, cache written; once on 1 thread, once with the default threads.
3. urdn, warm: the same evaluation again, ground truth read from the cache.

Imports (torch, cv2) are done before timing on both sides (Monodepth2's script imports torch too).

The metrics of 1 and 2 must agree to 1e-6 (relative); the ratios are printed.

Run: ``python benchmarks/bench_eval.py [--frames 697] [--keep DIR]``.
"""

from __future__ import annotations

import argparse
import shutil
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

import cv2  # noqa: E402, F401
import torch  # noqa: E402, F401  (Monodepth2's evaluate_depth.py imports torch too: import time is not timed)

import urdn_cli.calib.kitti  # noqa: E402, F401
import urdn_cli.data.kitti  # noqa: E402, F401
from tests.evaluate import kitti_fixture as K  # noqa: E402
from tests.evaluate import monodepth2_reference as md2  # noqa: E402
from urdn_cli.data.layouts.kitti_raw import velodyne_path  # noqa: E402
from urdn_cli.evaluate import evaluate  # noqa: E402
from urdn_cli.evaluate.metrics import METRICS  # noqa: E402
from urdn_cli.evaluate.sources import default_workers  # noqa: E402


def urdn_eval(root: Path, preds_path: Path, cache_dir: Path, workers: int | None) -> dict:
    """What `urdn eval --camera rectified --median-scaling --kind disparity` runs."""
    res = evaluate(root, split="eigen", predictions=preds_path, gt="velodyne", camera="rectified",
                   median_scaling=True, kind="disparity", cache_dir=cache_dir, workers=workers)
    return res.report["metrics"]


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--frames", type=int, default=697)
    ap.add_argument("--keep", type=Path, default=None, help="build the dataset here and keep it")
    args = ap.parse_args()
    tmp = Path(tempfile.mkdtemp(prefix="bench_eval_")) if args.keep is None else args.keep
    try:
        rng = np.random.default_rng(0)
        t = time.perf_counter()
        scans = (K.street_scan(rng) for _ in range(args.frames))
        lines = K.write_layout(tmp, list(scans))
        n_pts = np.mean([velodyne_path(tmp / ln.split()[0], int(ln.split()[1])).stat().st_size / 16
                         for ln in lines[:20]])
        print(f"dataset: {len(lines)} scans of {n_pts:,.0f} points at 1242x375, built in "
              f"{time.perf_counter() - t:.1f} s")

        t = time.perf_counter()
        gt = md2.export_gt_depths(lines, str(tmp))
        t_export = time.perf_counter() - t
        preds = K.disparities_from_gt(gt, rng)  # a plausible network's output (not timed)
        np.save(tmp / "pred_disps.npy", preds)
        t = time.perf_counter()
        ref = md2.evaluate(gt, preds, "eigen", median_scaling=True)
        t_md2_eval = time.perf_counter() - t
        t_md2 = t_export + t_md2_eval
        del gt

        pred = tmp / "pred_disps.npy"
        t = time.perf_counter()
        one = urdn_eval(tmp, pred, tmp / "cache1", workers=1)
        t_one = time.perf_counter() - t
        nw = default_workers()
        t = time.perf_counter()
        cold = urdn_eval(tmp, pred, tmp / "cache", workers=None)
        t_cold = time.perf_counter() - t
        t = time.perf_counter()
        warm = urdn_eval(tmp, pred, tmp / "cache", workers=None)
        t_warm = time.perf_counter() - t

        for got in (one, cold, warm):
            np.testing.assert_allclose([got[k] for k in METRICS], ref, rtol=1e-6)
        print(f"Monodepth2 two-step: export {t_export:.1f} s + evaluate {t_md2_eval:.1f} s = {t_md2:.1f} s")
        print(f"urdn eval, cold, 1 thread:   {t_one:.1f} s  -> {t_md2 / t_one:.1f}x faster")
        print(f"urdn eval, cold, {nw} threads:  {t_cold:.1f} s  -> {t_md2 / t_cold:.1f}x faster")
        print(f"urdn eval, warm (GT cache):  {t_warm:.1f} s  -> {t_md2 / t_warm:.1f}x faster")
        print("metrics equal to Monodepth2's to 1e-6: " + ", ".join(f"{k} {cold[k]:.4f}" for k in METRICS))
    finally:
        if args.keep is None:
            shutil.rmtree(tmp, ignore_errors=True)


if __name__ == "__main__":
    main()
