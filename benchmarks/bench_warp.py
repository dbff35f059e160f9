"""Warp step cost: rays from the LUT → transform → the model's own project → grid_sample, forward and
backward, for brown_conrady, polynomial and double_sphere (and rectilinear through the same generic path, which
separates the pipeline's own overhead from each model's projection cost), as a ratio to the same step on a pinhole
camera written the Monodepth2 way (K⁻¹ backprojection, K·T projection; layers.py BackprojectDepth
and Project3D). 608×224, batch 4, float32, CPU. Runs are interleaved (baseline, candidate, baseline…)
and the ratio is the median of per-round ratios, so load from other processes cancels out.

    python benchmarks/bench_warp.py [--rounds 7] [--size 608x224] [--batch 4]
"""

from __future__ import annotations

import argparse
import statistics
import time

import torch
import torch.nn.functional as F
from lenses import euroc_ds, kitti02, woodscape_fv

from urdn_cli.cameras import create
from urdn_cli.lut import bake
from urdn_cli.train.view_synthesis import WarpGeometry, warp


def cameras(W: int, H: int):
    """Real lenses scaled to W×H: KITTI raw 02, WoodScape FV, EuRoC double sphere (Basalt)."""
    kitti, ws, ds = kitti02(), woodscape_fv(), euroc_ds()
    pin = create("rectilinear", width=W, height=H, fx=0.58 * W, fy=1.92 * H, cx=(W - 1) / 2, cy=(H - 1) / 2)
    return {"rectilinear": pin, **{c.model: c.scaled(W, H) for c in (kitti, ws, ds)}}


class Monodepth2Warp:
    """Monodepth2's BackprojectDepth + Project3D + grid_sample for a pinhole K."""

    def __init__(self, B: int, H: int, W: int, K: torch.Tensor):
        v, u = torch.meshgrid(torch.arange(H, dtype=torch.float32), torch.arange(W, dtype=torch.float32), indexing="ij")
        self.pix = torch.stack([u.flatten(), v.flatten(), torch.ones(H * W)], 0)[None].expand(B, 3, -1)
        self.ones = torch.ones(B, 1, H * W)
        self.K = K[None].expand(B, 4, 4)
        self.inv_K = torch.linalg.inv(K)[None].expand(B, 4, 4)
        self.B, self.H, self.W = B, H, W

    def __call__(self, src, depth, T):
        cam = self.inv_K[:, :3, :3] @ self.pix
        cam = depth.view(self.B, 1, -1) * cam
        cam = torch.cat([cam, self.ones], 1)
        P = (self.K @ T)[:, :3, :]
        p = P @ cam
        pix = p[:, :2] / (p[:, 2:3] + 1e-7)
        pix = pix.view(self.B, 2, self.H, self.W).permute(0, 2, 3, 1)
        pix = torch.stack([pix[..., 0] / (self.W - 1), pix[..., 1] / (self.H - 1)], -1)
        pix = (pix - 0.5) * 2
        return F.grid_sample(src, pix, padding_mode="border", align_corners=True)


def _pose(B):
    T = torch.eye(4).repeat(B, 1, 1)
    T[:, 2, 3] = 0.8
    T[:, 0, 3] = 0.05
    return T


def _time(fn, reps: int) -> float:
    best = float("inf")
    for _ in range(reps):
        t = time.perf_counter()
        fn()
        best = min(best, time.perf_counter() - t)
    return best


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--rounds", type=int, default=7)
    ap.add_argument("--reps", type=int, default=3)
    ap.add_argument("--size", default="608x224")
    ap.add_argument("--batch", type=int, default=4)
    a = ap.parse_args()
    W, H = (int(x) for x in a.size.split("x"))
    B = a.batch
    torch.manual_seed(0)
    src = torch.rand(B, 3, H, W)
    depth0 = 5 + 10 * torch.rand(B, 1, H, W)
    T0 = _pose(B)
    fx = 0.58 * W
    K = torch.tensor([[fx, 0, (W - 1) / 2, 0], [0, 1.92 * H, (H - 1) / 2, 0], [0, 0, 1, 0], [0, 0, 0, 1.0]])
    md2 = Monodepth2Warp(B, H, W, K)

    def base():
        d = depth0.clone().requires_grad_(True)
        T = T0.clone().requires_grad_(True)
        md2(src, d, T).mean().backward()

    print(f"warp step, forward+backward, {W}x{H}, batch {B}, {torch.get_num_threads()} threads")
    print(f"{'model':16s} {'ours ms':>9s} {'pinhole ms':>11s} {'ratio':>7s}")
    for model, cam in cameras(W, H).items():
        lut = bake(cam, (W, H), scales=1)
        geom = WarpGeometry.build(cam, lut.rays(0), lut.valid(0))
        output = "distance" if cam.spec.wide else "depth"

        def ours(geom=geom, output=output):
            d = depth0.clone().requires_grad_(True)
            T = T0.clone().requires_grad_(True)
            out = warp(src, d, T, geom, output)
            (out["image"] * out["valid"]).mean().backward()

        ours()
        base()
        ratios, to, tb = [], [], []
        for _ in range(a.rounds):
            b1 = _time(base, a.reps)
            o = _time(ours, a.reps)
            b2 = _time(base, a.reps)
            ratios.append(o / min(b1, b2))
            to.append(o)
            tb.append(min(b1, b2))
        print(
            f"{model:16s} {1e3 * statistics.median(to):9.1f} {1e3 * statistics.median(tb):11.1f} "
            f"{statistics.median(ratios):7.3f}"
        )


if __name__ == "__main__":
    main()
