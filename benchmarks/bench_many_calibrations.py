"""Many calibrations in one batch: the cost of the mixed-batch warp, and the memory of the table bank.

1. The warp step (back-project, move, project, grid_sample; forward and backward) on a batch of 4 with
   4 distinct KITTI raw calibrations (camera 02 and 03 of two dates: KITTI's 2011_09_26 values and a
   second date perturbed by a few per cent, as ``urdn synth --dates`` does), each sample warped with
   its own rays and projection (``BatchGeometry``, built from the bank every step as training does;
   ``--warps N`` warps per geometry built: 1 by default, the worst case; a training step warps
   each source frame of both sequences with one geometry, 4 times per scale, over every scale
   when the loss is at full resolution), against the one-camera path (the same batch, every
   sample with one camera's geometry): camera 03,
   which like the mixed batch has rays outside the lens's domain at this size (so both mask them:
   the like-for-like baseline), and camera 02, whose rays are all valid (no masking at all). 608×224,
   float32, CPU. Rounds are interleaved (one-camera, mixed, one-camera) and the ratio is the median of
   the per-round ratios, with their spread (min–max), so load from other processes cancels out.
2. The table bank of the 10 Eigen-Zhou calibrations (5 dates × cameras 02 and 03) at 608×224 with 4
   scales: bytes held by the warp geometry (``TableBank.nbytes``: the rays channel-first and divided
   by r_z, masks, parameters) and by the loaded tables themselves.

    python benchmarks/bench_many_calibrations.py [--rounds 7] [--reps 3] [--size 608x224] [--threads N]
                                                 [--clock wall|cpu] [--warps 1]

Where a mixed batch's extra time goes (608×224, batch 4, one thread, best of 15, on a loaded 2-core
machine): building its geometry and stacking its per-sample tables 0.7 ms, joining the runs' grids
and masks 0.35 ms, projecting 4 runs of one sample instead of one batch of 4 no measurable time
(−1.2 ms median, rounds −7 to +23 ms, of 30 ms): about 2 % of a 50 ms warp. What the ratio shows
beyond that is, presumably, reading four distinct ray tables (6.2 MiB) where the one-camera path
reads one (1.6 MiB) four times, and the machine's noise (not measured apart).

``--clock cpu`` times the process's CPU time (``time.process_time``) instead of wall time: on a
machine shared with other processes, with ``--threads 1``, it counts the work done, not the waits.
"""

from __future__ import annotations

import argparse
import statistics
import time

import numpy as np
import torch

from urdn_cli.cameras import Camera
from urdn_cli.data.synthetic import presets as P
from urdn_cli.data.synthetic.writer import perturbed_cameras
from urdn_cli.lut import bake
from urdn_cli.train.table_bank import TableBank
from urdn_cli.train.view_synthesis import BatchGeometry, WarpGeometry, warp


def kitti_cameras(dates: int) -> list[Camera]:
    """Cameras 02 and 03 of ``dates`` recording dates at KITTI's raw 1392×512 (date 0: KITTI's values)."""
    out = []
    for d in range(dates):
        cams = P.KITTI_CAM if d == 0 else perturbed_cameras(P.KITTI_CAM, np.random.default_rng([d, 2011]))
        for cid in ("02", "03"):
            K, D = cams[cid]["K"], cams[cid]["D"]
            out.append(Camera("brown_conrady", dict(fx=K[0], fy=K[4], cx=K[2], cy=K[5], k1=D[0], k2=D[1], p1=D[2],
                                                    p2=D[3], k3=D[4]), 1392, 512, name=f"date{d}_{cid}"))
    return out


def _pose(B):
    T = torch.eye(4).repeat(B, 1, 1)
    T[:, 2, 3] = 0.8
    T[:, 0, 3] = 0.05
    return T


CLOCK = time.perf_counter


def _time(fn, reps: int) -> float:
    best = float("inf")
    for _ in range(reps):
        t = CLOCK()
        fn()
        best = min(best, CLOCK() - t)
    return best


def bench_warp(W: int, H: int, rounds: int, reps: int, warps: int = 1) -> None:
    cams = [c.scaled(W, H) for c in kitti_cameras(2)]
    geoms = []
    for c in cams:
        lut = bake(c, (W, H), scales=1)
        geoms.append(WarpGeometry.build(c, lut.rays(0), lut.valid(0)))
    B = 4
    torch.manual_seed(0)
    src = torch.rand(B, 3, H, W)
    depth0 = 5 + 10 * torch.rand(B, 1, H, W)
    T0 = _pose(B)
    calib = torch.arange(B)

    def step(geom_of):
        geom = geom_of()
        for _ in range(warps):
            d = depth0.clone().requires_grad_(True)
            T = T0.clone().requires_grad_(True)
            out = warp(src, d, T, geom, "depth")
            (out["image"] * out["valid"]).mean().backward()

    valid_all = [g.all_valid for g in geoms]
    k_masked = next((k for k, v in enumerate(valid_all) if not v), 0)

    def one():
        step(lambda: geoms[k_masked])

    def one_valid():
        step(lambda: geoms[0])

    def mixed():
        step(lambda: BatchGeometry.select(geoms, calib))

    one()
    one_valid()
    mixed()
    ratios, ratios_v, tm, to, tv = [], [], [], [], []
    for _ in range(rounds):
        a = _time(one, reps)
        v = _time(one_valid, reps)
        m = _time(mixed, reps)
        b = _time(one, reps)
        ratios.append(m / min(a, b))
        ratios_v.append(m / v)
        tm.append(m)
        to.append(min(a, b))
        tv.append(v)
    clock = "CPU" if CLOCK is time.process_time else "wall"
    print(f"warp step, forward+backward, {W}x{H}, batch {B}, {torch.get_num_threads()} threads, "
          f"{warps} warp(s) per geometry built, {rounds} interleaved rounds of best-of-{reps}, {clock} time")
    print(f"  all rays valid: {valid_all} (cameras 02, 03 of date 0, then of date 1)")
    print(f"  one camera ({cams[k_masked].name}, masked)   {1e3 * statistics.median(to):8.1f} ms")
    print(f"  one camera ({cams[0].name}, all valid)  {1e3 * statistics.median(tv):8.1f} ms")
    print(f"  4 calibrations               {1e3 * statistics.median(tm):8.1f} ms")
    print(f"  ratio to the masked one-camera path     {statistics.median(ratios):6.3f}  "
          f"(rounds {min(ratios):.3f}–{max(ratios):.3f})")
    print(f"  ratio to the all-valid one-camera path  {statistics.median(ratios_v):6.3f}  "
          f"(rounds {min(ratios_v):.3f}–{max(ratios_v):.3f})")


def bench_memory(W: int, H: int, folder) -> None:
    cams = [c.scaled(W, H) for c in kitti_cameras(5)]
    t = time.perf_counter()
    bank = TableBank.build(cams, (W, H), 4, folder, "cpu")
    dt = time.perf_counter() - t
    geo = bank.nbytes()
    one = TableBank.build(cams[:1], (W, H), 4, folder, "cpu").nbytes()
    lut_bytes = 0
    for per_scale in {id(g): g for g in bank.geoms}.values():  # the distinct tables: rays float32 + valid bool
        for g in per_scale:
            lut_bytes += g.size[0] * g.size[1] * (3 * 4 + 1)
    print(f"table bank: {len(bank)} KITTI calibrations ({len({c.geometry_sha256() for c in cams})} distinct) at "
          f"{W}x{H}, 4 scales (built in {dt:.1f} s, tables baked or loaded)")
    print(f"  warp geometry  {geo / 2**20:8.1f} MiB  ({one / 2**20:.2f} MiB per calibration)")
    print(f"  tables         {lut_bytes / 2**20:8.1f} MiB  (rays float32 + valid per pixel per scale)")


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--rounds", type=int, default=7)
    ap.add_argument("--reps", type=int, default=3)
    ap.add_argument("--size", default="608x224")
    ap.add_argument("--threads", type=int, default=None)
    ap.add_argument("--clock", choices=("wall", "cpu"), default="wall")
    ap.add_argument("--warps", type=int, default=1, help="warps per geometry built (a training step: 16)")
    ap.add_argument("--skip-memory", action="store_true")
    a = ap.parse_args()
    global CLOCK
    CLOCK = time.process_time if a.clock == "cpu" else time.perf_counter
    if a.threads:
        torch.set_num_threads(a.threads)
    W, H = (int(x) for x in a.size.split("x"))
    bench_warp(W, H, a.rounds, a.reps, a.warps)
    if a.skip_memory:
        return
    import tempfile

    with tempfile.TemporaryDirectory() as tmp:
        bench_memory(W, H, tmp)


if __name__ == "__main__":
    main()
