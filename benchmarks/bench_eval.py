"""Eigen-split evaluation from raw velodyne scans: urdn against Monodepth2's two-step method, in one run.

A synthetic KITTI raw layout with the real 2011_09_26 calibration holds N (default 697, the Eigen
test split's size) HDL-64-like scans of ~121k points each (64 beams × 1900 azimuths), and
predictions at 640×192 are disparities of a street. Timed, on the same files:

1. Monodepth2 (baseline): ``export_gt_depth.py`` (``generate_depth_map`` per scan: calibration
   parsed per scan, projection, ``Counter`` duplicate loop, float32 dense maps), then
   ``evaluate_depth.py``'s loop (dense masks, median scaling). Transcribed from the published code
   in ``tests/evaluate/monodepth2_reference.py``.
2. urdn, cold: ``urdn_cli.evaluate.evaluate`` when the dataset readers are available (else the same
   library calls directly): vectorised projection to sparse maps, sparse protocol, cache written.
3. urdn, warm: the same evaluation again, ground truth read from the cache.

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
from tests.evaluate import kitti_fixture as K  # noqa: E402
from tests.evaluate import monodepth2_reference as md2  # noqa: E402
from urdn_cli.evaluate.metrics import METRICS  # noqa: E402


def urdn_eval(root: Path, lines: list[str], preds_path: Path, cache_dir: Path) -> dict:
    """The library path `urdn eval` runs (falls back to the direct calls without urdn_cli.data)."""
    try:
        from urdn_cli import data  # noqa: F401
        from urdn_cli.data import frame_paths  # noqa: F401
    except ImportError:
        return _urdn_direct(root, lines, preds_path, cache_dir)
    from urdn_cli.evaluate import evaluate

    res = evaluate(root, split="eigen", predictions=preds_path, gt="velodyne", camera="rectified",
                   median_scaling=True, kind="disparity", cache_dir=cache_dir)
    return res.report["metrics"]


def _urdn_direct(root: Path, lines: list[str], preds_path: Path, cache_dir: Path) -> dict:
    from urdn_cli.calib.kitti import read_kitti_calib, velo_to_cam
    from urdn_cli.evaluate import cache as C
    from urdn_cli.evaluate import groundtruth as G
    from urdn_cli.evaluate.metrics import mean_errors
    from urdn_cli.evaluate.protocol import Protocol, evaluate_image

    day = root / K.DATE
    key = C.KeyBuilder("velodyne", "rectified")
    files = []
    for ln in lines:
        folder, frame, _ = ln.split()
        f = root / folder / "velodyne_points" / "data" / f"{int(frame):010d}.bin"
        files.append(f)
        key.add(ln)
        key.add_file_stat(f)
    key.add_file_content(day / "calib_cam_to_cam.txt")
    digest = key.hexdigest()
    cpath = C.cache_path(cache_dir, "eigen_velodyne_rectified", digest)
    maps = C.load(cpath, digest)
    if maps is None:
        c2c = read_kitti_calib(day / "calib_cam_to_cam.txt")
        p = G.kitti_rect_projection(c2c, velo_to_cam(day / "calib_velo_to_cam.txt"))
        shape = G.rect_image_shape(c2c)
        maps = [G.rectified_gt(G.load_velodyne(f), p, shape) for f in files]
        C.save(cpath, digest, maps)
    preds = np.load(preds_path, mmap_mode="r")
    proto = Protocol(median_scaling=True, kind="disparity")
    return mean_errors([evaluate_image(m, np.asarray(preds[i]), proto).errors for i, m in enumerate(maps)])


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
        preds = K.smooth_disparities(rng, len(lines))
        np.save(tmp / "pred_disps.npy", preds)
        n_pts = np.mean([(tmp / ln.split()[0] / "velodyne_points" / "data" / f"{int(ln.split()[1]):010d}.bin")
                         .stat().st_size / 16 for ln in lines[:20]])
        print(f"dataset: {len(lines)} scans of {n_pts:,.0f} points at 1242x375, built in "
              f"{time.perf_counter() - t:.1f} s")

        t = time.perf_counter()
        gt = md2.export_gt_depths(lines, str(tmp))
        t_export = time.perf_counter() - t
        t = time.perf_counter()
        ref = md2.evaluate(gt, preds, "eigen", median_scaling=True)
        t_md2_eval = time.perf_counter() - t
        t_md2 = t_export + t_md2_eval
        del gt

        cache_dir = tmp / "cache"
        t = time.perf_counter()
        cold = urdn_eval(tmp, lines, tmp / "pred_disps.npy", cache_dir)
        t_cold = time.perf_counter() - t
        t = time.perf_counter()
        warm = urdn_eval(tmp, lines, tmp / "pred_disps.npy", cache_dir)
        t_warm = time.perf_counter() - t

        np.testing.assert_allclose([cold[k] for k in METRICS], ref, rtol=1e-6)
        np.testing.assert_allclose([warm[k] for k in METRICS], ref, rtol=1e-6)
        print(f"Monodepth2 two-step: export {t_export:.1f} s + evaluate {t_md2_eval:.1f} s = {t_md2:.1f} s")
        print(f"urdn eval, cold (projects, writes cache): {t_cold:.1f} s  -> {t_md2 / t_cold:.1f}x faster")
        print(f"urdn eval, warm (ground truth from cache): {t_warm:.1f} s  -> {t_md2 / t_warm:.1f}x faster")
        print("metrics equal to Monodepth2's to 1e-6: " + ", ".join(f"{k} {cold[k]:.4f}" for k in METRICS))
    finally:
        if args.keep is None:
            shutil.rmtree(tmp, ignore_errors=True)


if __name__ == "__main__":
    main()
