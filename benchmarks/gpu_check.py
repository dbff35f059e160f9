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

    python benchmarks/gpu_check.py [--steps 20] [--skip-loader] [--skip-test]

Prints one table per part; report the card it names. Exits 1 when a part fails.

Without a GPU, ``--device cpu --smoke`` runs every part end to end on small inputs (64×32, batch 1,
2 steps, no warm-up, one thread; AMP is CPU bf16 autocast, slow; the CUDA test is collected and
skipped; the loader at 1 worker on 8 samples): a check that the script works, not a measurement
(``tests/train/test_gpu_check.py`` runs it).
"""

from __future__ import annotations

import argparse
import contextlib
import os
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


def sync(device: torch.device) -> None:
    if device.type == "cuda":
        torch.cuda.synchronize()


#: (full, batch, W, H) -> (the collated CPU batch, rays, valid) shared by the configurations
_INPUTS: dict = {}


def make_step(preset_name: str, full: bool, amp: bool, channels_last: bool, device, batch: int = 0,
              size: tuple[int, int] = (608, 224), warmup: int = 3):
    """One training step as the Trainer runs it (compute_tensors + guarded_step) at ``size`` (W, H):
    ``full`` urdn's objective on the KITTI raw camera, else the Monodepth2-like one on the pinhole.
    Returns (step function, batch size)."""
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

    device = torch.device(device)
    cfg = preset(preset_name)
    W, H = size
    raw = kitti02().scaled(W, H)
    cam = raw if full else create("rectilinear", width=W, height=H, fx=raw.params["fx"], fy=raw.params["fy"],
                                  cx=raw.params["cx"], cy=raw.params["cy"], name="pinhole")
    B = batch or cfg.optim.batch_size
    key = (full, B, W, H)
    if key not in _INPUTS:  # rendering the scenes takes seconds a sample: once per camera and batch size
        ds = SceneDataset(cam, n=B, seed=0)
        lut = bake(cam, (W, H), scales=1)
        _INPUTS[key] = collate([ds[i] for i in range(B)]), lut.rays(0), lut.valid(0)
    cpu_batch, rays, valid = _INPUTS[key]
    geom = WarpGeometry.build(cam, rays, valid, device)
    torch.manual_seed(0)
    depth = DepthNet(cfg.model.encoder_layers, "depth", super_resolution=full).to(device)
    pose = PoseNet().to(device)
    if channels_last:
        depth, pose = depth.to(memory_format=torch.channels_last), pose.to(memory_format=torch.channels_last)
    params = list(depth.parameters()) + list(pose.parameters())
    opt = ranger(params)
    make_capturable(opt, device)
    s = ObjectiveSettings.of(output="depth", backward_sequence=full, cross_sequence=full)
    autocast = (lambda: torch.autocast(device.type, dtype=torch.bfloat16)) if amp else None
    cuda = device.type == "cuda"
    pinned = {k: (v.pin_memory() if torch.is_tensor(v) and cuda else v) for k, v in cpu_batch.items()}

    def step():
        batch = {k: (v.to(device, non_blocking=True) if torch.is_tensor(v) else v) for k, v in pinned.items()}
        opt.zero_grad()
        res = compute_tensors(batch, depth, pose, geom, s, autocast)
        res["loss"].backward()
        guarded_step(opt, ~res["empty"] & grads_finite(params))

    for _ in range(warmup):  # warm-up (cuDNN autotuning, allocator)
        step()
    sync(device)
    return step, B


def throughput(steps: int, device: torch.device, size: tuple[int, int] = (608, 224), presets=("tiny", "paper"),
               amps=(True, False), cls=(True, False), batch: int = 0, warmup: int = 3) -> None:
    cuda = device.type == "cuda"
    if cuda:
        torch.backends.cudnn.benchmark = True
    W, H = size
    half = max(1, steps // 2)
    print(f"\n2. training throughput at {W}x{H} on {device.type}, {2 * half} steps each after {warmup} warm-up "
          f"steps (images/s; GPU util %)")
    print(f"{'preset':7s} {'amp':>4s} {'cl':>3s} {'batch':>5s} {'urdn img/s':>11s} {'util':>5s} "
          f"{'md2-pinhole img/s':>18s} {'util':>5s} {'cost ratio':>10s}")
    for name in presets:
        for amp in amps:
            for cl in cls:
                try:
                    ours, B = make_step(name, True, amp, cl, device, batch, size, warmup)
                    base, _ = make_step(name, False, amp, cl, device, batch, size, warmup)
                except torch.OutOfMemoryError:
                    print(f"{name:7s} {amp!s:>4s} {cl!s:>3s}  out of memory")
                    torch.cuda.empty_cache()
                    continue
                t_o, t_b, u_o, u_b = [], [], [], []
                for _ in range(2):  # interleaved halves
                    for fn, ts, us in ((ours, t_o, u_o), (base, t_b, u_b)):
                        with Utilisation() if cuda else contextlib.nullcontext() as u:
                            sync(device)
                            t = time.perf_counter()
                            for _ in range(half):
                                fn()
                            sync(device)
                            ts.append((time.perf_counter() - t) / half)
                        if u is not None and u.mean is not None:
                            us.append(u.mean)
                mo, mb = statistics.median(t_o), statistics.median(t_b)
                uo = f"{statistics.mean(u_o):.0f}" if u_o else "-"
                ub = f"{statistics.mean(u_b):.0f}" if u_b else "-"
                print(f"{name:7s} {amp!s:>4s} {cl!s:>3s} {B:5d} {B / mo:11.1f} {uo:>5s} {B / mb:18.1f} {ub:>5s} "
                      f"{mo / mb:10.2f}")
                del ours, base
                if cuda:
                    torch.cuda.empty_cache()


def _flags(text: str) -> tuple[bool, ...]:
    """"on,off" -> (True, False)."""
    return tuple({"on": True, "off": False}[v.strip()] for v in text.split(","))


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--device", default="cuda", choices=("cuda", "cpu"))
    ap.add_argument("--smoke", action="store_true", help="small inputs, every part: checks the script only")
    ap.add_argument("--steps", type=int, default=20)
    ap.add_argument("--size", default="608x224", help="WxH of the throughput runs")
    ap.add_argument("--presets", default="tiny,paper")
    ap.add_argument("--amp", default="on,off")
    ap.add_argument("--channels-last", default="on,off")
    ap.add_argument("--skip-loader", action="store_true")
    ap.add_argument("--skip-test", action="store_true")
    a = ap.parse_args()
    device = torch.device(a.device)
    if device.type == "cuda" and not torch.cuda.is_available():
        sys.exit("gpu_check: no CUDA device (--device cpu --smoke checks that the script runs)")
    size = tuple(int(v) for v in a.size.lower().split("x"))
    steps, batch, warmup = a.steps, 0, 3
    if a.smoke:
        size, steps, batch, warmup = (64, 32), 2, 1, 0
        if device.type == "cpu":
            torch.set_num_threads(1)  # a shared CPU: one thread is several times faster than an oversubscribed pool
    if device.type == "cuda":
        print(f"card: {torch.cuda.get_device_name(0)}; torch {torch.__version__}; "
              f"{torch.cuda.get_device_properties(0).total_memory / 2**30:.0f} GiB")
    else:
        print(f"device: cpu ({torch.get_num_threads()} threads); torch {torch.__version__}"
              + ("; smoke run: not a measurement" if a.smoke else ""))
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([str(HERE.parent), os.environ.get("PYTHONPATH", "")])}
    failed = []
    if not a.skip_test:
        print("\n1. no host synchronisation in a CUDA training step (sync debug mode 'error'):")
        # the smoke run collects the CUDA test only (skipped without CUDA); the CPU counting tests take minutes
        select = "cuda" if a.smoke else "cuda or cpu_training"
        r = subprocess.run([sys.executable, "-m", "pytest", "-q", "-p", "no:cacheprovider", "-rs",
                            str(HERE.parent / "tests/train/test_no_sync.py"), "-k", select],
                           cwd=HERE.parent, capture_output=True, text=True, env=env)
        print("\n".join(r.stdout.strip().splitlines()[-8:]))
        if r.returncode != 0:
            failed.append("test")
    throughput(steps, device, size, tuple(a.presets.split(",")), _flags(a.amp), _flags(a.channels_last), batch,
               warmup)
    if not a.skip_loader:
        print("\n3. data loader (bench_data.py part 1)", flush=True)
        args = ["--reps", "1", "--samples", "8", "--workers", "1"] if a.smoke else \
            ["--reps", "2", "--samples", "48", "--workers", "1,4,8"]
        r = subprocess.run([sys.executable, str(HERE / "bench_data.py"), *args, "--skip", "part2"], cwd=HERE, env=env)
        if r.returncode != 0:
            failed.append("loader")
    if failed:
        sys.exit(f"gpu_check: failed: {', '.join(failed)}")


if __name__ == "__main__":
    main()
