"""Training throughput (images/s) of the ``tiny`` and ``paper`` presets on this machine.

One optimisation step = depth net on the frames it needs, pose net on both pairs, view synthesis at
4 scales, every loss term, backward, Ranger step. Batches come from an analytic scene rendered
through the KITTI raw camera (brown_conrady) at the preset's size, so no dataset is needed. The
baseline, run in the same process (steps interleaved, medians), is the Monodepth2-equivalent
objective on the same camera (no backward sequence, no cross-sequence consistency, plain
upsampling): the cost ratio (time per
step, ours / baseline) is what the paper's extra components cost.

    python benchmarks/bench_train.py [--presets tiny,paper] [--steps 3] [--batch N]
"""

from __future__ import annotations

import argparse
import statistics
import sys
import time
from pathlib import Path

import torch
from lenses import kitti02

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))  # tests.analytic (the analytic scenes)
from tests.analytic import SceneDataset  # noqa: E402
from urdn_cli.lut import bake  # noqa: E402
from urdn_cli.nets import DepthNet, PoseNet  # noqa: E402
from urdn_cli.train.config import auto_size, preset  # noqa: E402
from urdn_cli.train.objective import ObjectiveSettings, compute  # noqa: E402
from urdn_cli.train.optim import ranger  # noqa: E402
from urdn_cli.train.trainer import collate  # noqa: E402
from urdn_cli.train.view_synthesis import WarpGeometry  # noqa: E402

KITTI = kitti02()


def make_step(name: str, full: bool, batch: int = 0):
    """One optimisation step of preset ``name`` (full objective, or the Monodepth2-like baseline)."""
    cfg = preset(name)
    W, H = auto_size(name, KITTI.width, KITTI.height)
    cam = KITTI.scaled(W, H)
    B = batch or cfg.optim.batch_size
    ds = SceneDataset(cam, n=B, seed=0)
    batch = collate([ds[i] for i in range(B)])
    lut = bake(cam, (W, H), scales=1)
    geom = WarpGeometry.build(cam, lut.rays(0), lut.valid(0))
    torch.manual_seed(0)
    depth = DepthNet(18, "depth", super_resolution=full)
    pose = PoseNet()
    opt = ranger(list(depth.parameters()) + list(pose.parameters()))
    s = ObjectiveSettings.of(output="depth", backward_sequence=full, cross_sequence=full)

    def step():
        opt.zero_grad()
        compute(batch, depth, pose, geom, s)["loss"].backward()
        opt.step()

    step()  # warm-up
    return step, B


def timed(fn) -> float:
    t = time.perf_counter()
    fn()
    return time.perf_counter() - t


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--presets", default="tiny,paper")
    ap.add_argument("--steps", type=int, default=3)
    ap.add_argument("--batch", type=int, default=0, help="override the preset's batch (paper's 20 needs >23 GB)")
    a = ap.parse_args()
    print(f"training throughput, CPU, {torch.get_num_threads()} threads (images/s; higher is better)")
    print(f"{'preset':8s} {'size':>8s} {'batch':>5s} {'urdn img/s':>11s} {'md2-like img/s':>15s} {'cost ratio':>10s}")
    for name in a.presets.split(","):
        W, H = auto_size(name, KITTI.width, KITTI.height)
        ours, B = make_step(name, True, a.batch)
        base, _ = make_step(name, False, a.batch)
        to, tb = [], []
        for _ in range(a.steps):  # interleaved, so that load from elsewhere hits both alike
            to.append(timed(ours))
            tb.append(timed(base))
        mo, mb = statistics.median(to), statistics.median(tb)
        print(f"{name:8s} {f'{W}x{H}':>8s} {B:5d} {B / mo:11.2f} {B / mb:15.2f} {mo / mb:10.2f}")


if __name__ == "__main__":
    main()
