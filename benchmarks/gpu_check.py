"""The GPU check of issue 15, prepared to run in one go on a machine with a CUDA card (not run yet:
the session that wrote it had no GPU).

1. The no-host-synchronisation test under ``torch.cuda.set_sync_debug_mode("error")``
   (``tests/train/test_no_sync.py -k cuda``).
2. Training throughput (images/s, one optimisation step = what ``Trainer`` does: depth + pose nets,
   view synthesis at 4 scales, every loss term, backward, guarded Ranger step) of the ``tiny`` and
   ``paper`` presets at 608×224 on the KITTI raw camera (brown_conrady), AMP (bf16) on and off,
   channels_last on and off; the GPU utilisation (``nvidia-smi`` sampled every 100 ms) over each.
   Baseline on the same card, interleaved: the Monodepth2-like objective (no backward sequence, no
   cross-sequence term, plain upsampling) on the rectified pinhole camera.
3. The data loader at 1, 4 and 8 workers against the Monodepth2-style loader
   (``benchmarks/bench_data.py``, part 1).

    python benchmarks/gpu_check.py [--steps 20] [--skip-loader]

Prints one table per part; report the card it names.
"""

from __future__ import annotations

import argparse
import contextlib
import statistics
import subprocess
import sys
import threading
import time
from pathlib import Path

import torch

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))
sys.path.insert(0, str(HERE.parent))  # tests.analytic (the analytic scenes)


class Utilisation:
    """``nvidia-smi`` GPU utilisation samples (percent) while the ``with`` block runs."""

    def __init__(self, period_ms: int = 100):
        self.period, self.samples, self.proc = period_ms, [], None

    def __enter__(self):
        try:
            self.proc = subprocess.Popen(["nvidia-smi", "--query-gpu=utilization.gpu", "--format=csv,noheader,nounits",
                                          f"-lms={self.period}"], stdout=subprocess.PIPE, text=True)
        except OSError:
            self.proc = None
            return self
        self.thread = threading.Thread(target=self._read, daemon=True)
        self.thread.start()
        return self

    def _read(self):
        for line in self.proc.stdout:
            with contextlib.suppress(ValueError):
                self.samples.append(float(line.strip().split(",")[0]))

    def __exit__(self, *exc):
        if self.proc is not None:
            self.proc.terminate()
            self.proc.wait(timeout=10)

    @property
    def mean(self) -> float | None:
        return statistics.mean(self.samples) if self.samples else None


def make_step(preset_name: str, full: bool, amp: bool, channels_last: bool, device, batch: int = 0):
    """One training step as the Trainer runs it (compute_tensors + guarded_step) at 608×224."""
    from lenses import kitti02

    from tests.analytic import SceneDataset
    from urdn_cli.cameras import create
    from urdn_cli.lut import bake
    from urdn_cli.nets import DepthNet, PoseNet
    from urdn_cli.train.config import preset
    from urdn_cli.train.loader import collate
    from urdn_cli.train.objective import ObjectiveSettings, compute_tensors
    from urdn_cli.train.optim import ranger
    from urdn_cli.train.step import grads_finite, guarded_step, make_capturable
    from urdn_cli.train.view_synthesis import WarpGeometry

    cfg = preset(preset_name)
    W, H = 608, 224
    raw = kitti02().scaled(W, H)
    cam = raw if full else create("rectilinear", width=W, height=H, fx=raw.params["fx"], fy=raw.params["fy"],
                                  cx=raw.params["cx"], cy=raw.params["cy"], name="pinhole")
    B = batch or cfg.optim.batch_size
    ds = SceneDataset(cam, n=B, seed=0)
    cpu_batch = collate([ds[i] for i in range(B)])
    lut = bake(cam, (W, H), scales=1)
    geom = WarpGeometry.build(cam, lut.rays(0), lut.valid(0), device)
    torch.manual_seed(0)
    depth = DepthNet(cfg.model.encoder_layers, "depth", super_resolution=full).to(device)
    pose = PoseNet().to(device)
    if channels_last:
        depth, pose = depth.to(memory_format=torch.channels_last), pose.to(memory_format=torch.channels_last)
    params = list(depth.parameters()) + list(pose.parameters())
    opt = ranger(params)
    make_capturable(opt, device)
    s = ObjectiveSettings(output="depth", backward_sequence=full, cross_sequence=full)
    autocast = (lambda: torch.autocast("cuda", dtype=torch.bfloat16)) if amp else None
    cuda = torch.device(device).type == "cuda"
    pinned = {k: (v.pin_memory() if torch.is_tensor(v) and cuda else v) for k, v in cpu_batch.items()}

    def step():
        batch = {k: (v.to(device, non_blocking=True) if torch.is_tensor(v) else v) for k, v in pinned.items()}
        opt.zero_grad()
        res = compute_tensors(batch, depth, pose, geom, s, autocast)
        res["loss"].backward()
        guarded_step(opt, ~res["empty"] & grads_finite(params))

    for _ in range(3):  # warm-up (cuDNN autotuning, allocator)
        step()
    if cuda:
        torch.cuda.synchronize()
    return step, B


def throughput(steps: int) -> None:
    device = torch.device("cuda")
    torch.backends.cudnn.benchmark = True
    print(f"\n2. training throughput at 608x224, {steps} steps each after 3 warm-up steps (images/s; GPU util %)")
    print(f"{'preset':7s} {'amp':>4s} {'cl':>3s} {'batch':>5s} {'urdn img/s':>11s} {'util':>5s} "
          f"{'md2-pinhole img/s':>18s} {'util':>5s} {'cost ratio':>10s}")
    for name in ("tiny", "paper"):
        for amp in (True, False):
            for cl in (True, False):
                try:
                    ours, B = make_step(name, True, amp, cl, device)
                    base, _ = make_step(name, False, amp, cl, device)
                except torch.cuda.OutOfMemoryError:
                    print(f"{name:7s} {amp!s:>4s} {cl!s:>3s}  out of memory")
                    torch.cuda.empty_cache()
                    continue
                t_o, t_b, u_o, u_b = [], [], [], []
                for _ in range(2):  # interleaved halves
                    for fn, ts, us in ((ours, t_o, u_o), (base, t_b, u_b)):
                        with Utilisation() as u:
                            torch.cuda.synchronize()
                            t = time.perf_counter()
                            for _ in range(steps // 2):
                                fn()
                            torch.cuda.synchronize()
                            ts.append((time.perf_counter() - t) / (steps // 2))
                        if u.mean is not None:
                            us.append(u.mean)
                mo, mb = statistics.median(t_o), statistics.median(t_b)
                uo = f"{statistics.mean(u_o):.0f}" if u_o else "-"
                ub = f"{statistics.mean(u_b):.0f}" if u_b else "-"
                print(f"{name:7s} {amp!s:>4s} {cl!s:>3s} {B:5d} {B / mo:11.1f} {uo:>5s} {B / mb:18.1f} {ub:>5s} "
                      f"{mo / mb:10.2f}")
                del ours, base
                torch.cuda.empty_cache()


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--steps", type=int, default=20)
    ap.add_argument("--skip-loader", action="store_true")
    ap.add_argument("--skip-test", action="store_true")
    a = ap.parse_args()
    if not torch.cuda.is_available():
        sys.exit("gpu_check: no CUDA device")
    print(f"card: {torch.cuda.get_device_name(0)}; torch {torch.__version__}; "
          f"{torch.cuda.get_device_properties(0).total_memory / 2**30:.0f} GiB")
    if not a.skip_test:
        print("\n1. no host synchronisation in a CUDA training step (sync debug mode 'error'):")
        r = subprocess.run([sys.executable, "-m", "pytest", "-q", "-p", "no:cacheprovider", "-rs",
                            str(HERE.parent / "tests/train/test_no_sync.py"), "-k", "cuda or cpu_training"],
                           cwd=HERE.parent, capture_output=True, text=True)
        print("\n".join(r.stdout.strip().splitlines()[-8:]))
    throughput(a.steps)
    if not a.skip_loader:
        print("\n3. data loader (bench_data.py part 1)")
        subprocess.run([sys.executable, str(HERE / "bench_data.py"), "--reps", "2", "--samples", "48",
                        "--workers", "1,4,8", "--skip", "part2"], cwd=HERE)


if __name__ == "__main__":
    main()
