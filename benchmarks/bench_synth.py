"""Speed of `urdn synth` at the training size 608×224 (run by hand: ``python benchmarks/bench_synth.py``).

Prints frames per second (wall clock and per CPU-second) and ratios against a baseline run in the same
process: the baseline renders with plain 2×2 supersampling (5 rays per pixel: 4 colour samples + the
pixel centre for the ground truth); the default is quincunx anti-aliasing (about 2 rays per pixel).
"""

from __future__ import annotations

import argparse
import shutil
import tempfile
import time
from pathlib import Path

import torch

from urdn_cli.data.synthetic import presets as P
from urdn_cli.data.synthetic import trajectory as TR
from urdn_cli.data.synthetic import world as Wd
from urdn_cli.data.synthetic.lidar import scan
from urdn_cli.data.synthetic.render import CameraRenderer
from urdn_cli.data.synthetic.writer import SynthOptions, synthesize


def _time(fn, n: int) -> tuple[float, float]:
    fn()  # warm-up
    w0, c0 = time.perf_counter(), time.process_time()
    for i in range(n):
        fn(i)
    return (time.perf_counter() - w0) / n, (time.process_time() - c0) / n


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--size", default="608x224")
    ap.add_argument("--frames", type=int, default=10)
    ap.add_argument("--threads", type=int, default=1)
    a = ap.parse_args()
    torch.set_num_threads(a.threads)
    W, H = map(int, a.size.split("x"))
    raw, rect = P.kitti_rigs()
    cam = raw.camera.scaled(W, H)
    traj, world = TR.make(0), Wd.generate(0, -90.0, 250.0, dynamic=True)
    print(f"urdn synth benchmark: {W}x{H}, {a.frames} frames, torch threads {a.threads}")
    res = {}
    for aa in ("grid", "quincunx"):
        r = CameraRenderer(cam, raw.T_vehicle_from_cam, antialias=aa)
        res[aa] = _time(lambda i=0, r=r: r.render(world, 0.1 * i, traj.T_world_from_vehicle(0.1 * i)), a.frames)
    base_w, base_c = res["grid"]
    for aa, (w, c) in res.items():
        print(f"  render {aa:9s} (brown_conrady): {1 / w:6.2f} frames/s wall, {1 / c:6.2f} per CPU-s; "
              f"speed vs 2x2 grid x{base_w / w:.2f} wall, x{base_c / c:.2f} CPU")
    ws = P.woodscape_rig()
    r = CameraRenderer(ws.camera.scaled(W, round(W * 966 / 1280)), ws.T_vehicle_from_cam)
    w, c = _time(lambda i=0: r.render(world, 0.1 * i, traj.T_world_from_vehicle(0.1 * i)), a.frames)
    print(f"  render quincunx (woodscape 190°, {W}x{round(W * 966 / 1280)}): {1 / w:6.2f} frames/s wall, "
          f"{1 / c:6.2f} per CPU-s")
    w, c = _time(lambda i=0: scan(world, 0.1 * i, traj.T_world_from_vehicle(0.1 * i) @ raw.T_vehicle_from_lidar),
                 max(2, a.frames // 2))
    print(f"  LiDAR 64 x 4000 (0.09°): {1 / w:6.2f} scans/s wall, {1 / c:6.2f} per CPU-s")
    tmp = Path(tempfile.mkdtemp())
    try:
        n = a.frames
        w0, c0 = time.perf_counter(), time.process_time()
        s = synthesize(SynthOptions(out=tmp / "k", camera="kitti", size=(W, H), sequences=1, frames=n,
                                    threads=a.threads))
        w, c = time.perf_counter() - w0, time.process_time() - c0
        print(f"  urdn synth kitti layout ({n} sync frames = {s['rendered']} renders + LiDAR + files): "
              f"{n / w:6.2f} sync frames/s wall, {s['rendered'] / w:6.2f} images/s wall, "
              f"{s['rendered'] / c:6.2f} images per CPU-s")
        w0, c0 = time.perf_counter(), time.process_time()
        s = synthesize(SynthOptions(out=tmp / "w", camera="woodscape_fv", size=(W, round(W * 966 / 1280)),
                                    sequences=1, frames=n, threads=a.threads))
        w, c = time.perf_counter() - w0, time.process_time() - c0
        print(f"  urdn synth woodscape layout ({s['rendered']} renders + LiDAR + files): "
              f"{s['rendered'] / w:6.2f} images/s wall, {s['rendered'] / c:6.2f} per CPU-s")
    finally:
        shutil.rmtree(tmp, ignore_errors=True)


if __name__ == "__main__":
    main()
