"""Data loading throughput: urdn's loader against a Monodepth2-style PIL loader, and the share of a
CPU training step spent waiting for data.

Part 1. Samples of 3 frames, each a 1392×512 PNG (KITTI raw's size; textured so that the files are
about as large as KITTI's), decoded and resized to 608×224 with the colour augmentation, batches of 4,
through the same ``DataLoader`` machinery (``train/loader.py``: persistent workers, prefetch 2) at 1
and 4 workers:

- ``urdn``: ``data.dataset.load_image`` (cv2 decode, INTER_AREA) and ``data.augment`` (p = 0.5);
- ``md2``: what Monodepth2's ``MonoDataset.__getitem__`` does (``Md2Triplets``: read step for
  step from ``datasets/mono_dataset.py``), with torchvision 0.2's transforms emulated in PIL
  (torchvision is not needed): ``PIL.Image.open(...).convert("RGB")``, a flip draw, ``Resize``
  with LANCZOS (``Image.ANTIALIAS``) to each of 4 scales, each from the one before,
  ``ColorJitter`` by ``ImageEnhance`` and an HSV hue shift (p = 0.5), ``to_tensor`` of every
  image and of its augmented copy, the native-size one included (Monodepth2 deletes those after);
- ``md2-1scale``: the same with Monodepth2's ``--scales 0`` (one scale: urdn's loss downsamples
  on the device, so this is the nearer work).

Configurations are interleaved, repetition by repetition (the machine may be shared); the table
gives the median and the range over repetitions, and the ratio urdn / baseline at equal workers.

Part 2. A CPU training run (``Trainer``, ``data.workers = 2``) on the same PNGs at ``--train-size``:
the share of wall time between log lines spent waiting for the next batch (``data_wait`` in
metrics.jsonl), first step (worker start-up) left out.

    python benchmarks/bench_data.py [--reps 3] [--samples 32] [--workers 1,4] [--train-steps 8]
"""

from __future__ import annotations

import argparse
import os
import random
import statistics
import tempfile
import time
from pathlib import Path

import cv2
import numpy as np
import torch

from urdn_cli.data import augment
from urdn_cli.data.dataset import load_image
from urdn_cli.train.loader import TrainLoader

SRC = (1392, 512)
DST = (608, 224)


def write_frames(folder: Path, n: int, seed: int = 0) -> list[Path]:
    """``n`` 1392×512 PNGs of a smooth texture with fine noise (compresses like a camera image)."""
    rng = np.random.default_rng(seed)
    paths = []
    W, H = SRC
    base = cv2.resize(rng.uniform(0, 255, (H // 16, W // 16, 3)).astype(np.float32), (W, H),
                      interpolation=cv2.INTER_CUBIC)
    for i in range(n):
        shift = np.roll(base, 7 * i, axis=1)
        img = np.clip(shift + rng.normal(0, 6, shift.shape), 0, 255).astype(np.uint8)
        p = folder / f"{i:010d}.png"
        cv2.imwrite(str(p), img)
        paths.append(p)
    return paths


class Triplets(torch.utils.data.Dataset):
    """Sample k: frames (k, k+1, k+2) of ``paths`` (wrapping), ``n`` samples."""

    def __init__(self, paths: list[Path], n: int):
        self.paths, self.n = paths, n

    def __len__(self) -> int:
        return self.n

    def frames(self, k: int) -> list[Path]:
        m = len(self.paths)
        return [self.paths[(k + j) % m] for j in range(3)]


class UrdnTriplets(Triplets):
    def __getitem__(self, k: int) -> dict:
        color = torch.from_numpy(np.stack([load_image(p, DST) for p in self.frames(k)]))
        return {"color": color, "color_aug": augment.monodepth2_jitter(color), "index": k}


class Md2Triplets(Triplets):
    """Monodepth2's ``MonoDataset.__getitem__`` + ``preprocess`` (``datasets/mono_dataset.py``,
    ``KITTIDataset.get_color``) with torchvision emulated in PIL, step for step:

    - the two draws (colour augmentation, flip: each p = 0.5); every frame ``pil_loader``-ed
      (``Image.open(...).convert("RGB")``) and flipped left-right when drawn;
    - ``K`` and ``pinv(K)`` at every scale;
    - scale s resized (LANCZOS, ``Image.ANTIALIAS``) from scale s − 1, the native image being −1;
    - every image, the native one included, ``to_tensor``-ed and jittered-then-``to_tensor``-ed (the
      same ``ColorJitter`` draw for all); the native ones then deleted;
    - one tensor per (frame, scale) key, stacked by the collate function.
    """

    K = np.array([[0.58, 0, 0.5, 0], [0, 1.92, 0.5, 0], [0, 0, 1, 0], [0, 0, 0, 1]], dtype=np.float32)

    def __init__(self, paths, n, scales: int = 4):
        super().__init__(paths, n)
        self.scales = scales

    def __getitem__(self, k: int) -> dict:
        from PIL import Image

        inputs: dict = {}
        do_color_aug = random.random() > 0.5
        do_flip = random.random() > 0.5
        for j, p in enumerate(self.frames(k)):
            with open(p, "rb") as f, Image.open(f) as img:
                im = img.convert("RGB")
            inputs[("color", j, -1)] = im.transpose(Image.FLIP_LEFT_RIGHT) if do_flip else im
        for s in range(self.scales):
            K = self.K.copy()
            K[0, :] *= DST[0] // 2**s
            K[1, :] *= DST[1] // 2**s
            inputs[("K", s)] = torch.from_numpy(K)
            inputs[("inv_K", s)] = torch.from_numpy(np.linalg.pinv(K))
        jitter = _pil_jitter_params() if do_color_aug else None
        for j in range(3):
            for s in range(self.scales):
                inputs[("color", j, s)] = inputs[("color", j, s - 1)].resize((DST[0] // 2**s, DST[1] // 2**s),
                                                                             Image.LANCZOS)
        for key in [key for key in inputs if key[0] == "color"]:
            im = inputs[key]
            inputs[key] = _to_tensor(im)
            inputs[("color_aug", *key[1:])] = _to_tensor(_pil_jitter(im, jitter) if jitter else im)
        for j in range(3):
            del inputs[("color", j, -1)], inputs[("color_aug", j, -1)]
        inputs["index"] = k  # (for counting)
        return inputs


def _to_tensor(im) -> torch.Tensor:
    """torchvision's ``to_tensor`` for an RGB PIL image: uint8 HWC -> float CHW / 255."""
    a = torch.from_numpy(np.array(im, dtype=np.uint8, copy=True))
    return a.permute(2, 0, 1).contiguous().float().div(255)


def _pil_jitter_params():
    """torchvision 0.2's ``ColorJitter.get_params(0.2, 0.2, 0.2, 0.1)`` (Monodepth2's pinned version):
    the four factors drawn in order, then the operations shuffled."""
    factors = [random.uniform(0.8, 1.2), random.uniform(0.8, 1.2), random.uniform(0.8, 1.2),
               random.uniform(-0.1, 0.1)]
    order = [0, 1, 2, 3]
    random.shuffle(order)
    return order, factors


def _pil_jitter(im, params):
    """torchvision's PIL functional ops: ImageEnhance brightness/contrast/colour, HSV hue shift."""
    from PIL import Image, ImageEnhance

    order, f = params
    for op in order:
        if op == 0:
            im = ImageEnhance.Brightness(im).enhance(f[0])
        elif op == 1:
            im = ImageEnhance.Contrast(im).enhance(f[1])
        elif op == 2:
            im = ImageEnhance.Color(im).enhance(f[2])
        else:
            h, s, v = im.convert("HSV").split()
            a = np.array(h, dtype=np.uint8)
            a += np.uint8(int(f[3] * 255) % 256)  # torchvision's np.uint8(hue · 255), wrapping as uint8
            im = Image.merge("HSV", (Image.fromarray(a, "L"), s, v)).convert("RGB")
    return im


def one_epoch(loader: TrainLoader, epoch: int) -> float:
    t = time.perf_counter()
    n = 0
    for b in loader.epoch(epoch):
        n += len(b["index"])
    return n / (time.perf_counter() - t)


def part1(paths, samples: int, workers: list[int], reps: int, batch: int) -> None:
    kinds = {"urdn": UrdnTriplets(paths, samples), "md2": Md2Triplets(paths, samples, 4),
             "md2-1scale": Md2Triplets(paths, samples, 1)}
    loaders = {(k, w): TrainLoader(ds, batch, seed=0, workers=w) for k, ds in kinds.items() for w in workers}
    rates: dict = {key: [] for key in loaders}
    for ld in loaders.values():
        one_epoch(ld, 0)  # warm-up: workers started, files in the page cache
    for r in range(reps):
        for key, ld in loaders.items():  # interleaved: load from elsewhere hits every configuration alike
            rates[key].append(one_epoch(ld, r + 1))
    for ld in loaders.values():
        ld.close()
    print(f"\nPart 1: 3-frame samples, {SRC[0]}x{SRC[1]} PNG -> {DST[0]}x{DST[1]}, batch {batch}, "
          f"{samples} samples per pass, {reps} passes (median [min, max])")
    print(f"{'loader':>11s} {'workers':>7s} {'samples/s':>22s} {'frames/s':>10s} {'urdn / this':>24s}")
    for (k, w), v in rates.items():
        ours = rates[("urdn", w)]
        ratio = [a / b for a, b in zip(ours, v, strict=True)]
        rr = "" if k == "urdn" else f"{statistics.median(ratio):.2f} [{min(ratio):.2f}, {max(ratio):.2f}]"
        print(f"{k:>11s} {w:7d} {statistics.median(v):9.2f} [{min(v):5.2f}, {max(v):5.2f}] "
              f"{3 * statistics.median(v):10.1f} {rr:>24s}")


class TrainTriplets(UrdnTriplets):
    """The MonoDataset item layout on the benchmark PNGs, at ``size``."""

    def __init__(self, paths, n, size):
        super().__init__(paths, n)
        self.size = size

    def __getitem__(self, k: int) -> dict:
        color = torch.from_numpy(np.stack([load_image(p, self.size) for p in self.frames(k)]))
        W, H = self.size
        return {"color": color, "color_aug": augment.monodepth2_jitter(color),
                "displacement": torch.tensor([1.0, 1.0]), "mask": torch.ones(1, H, W), "index": k, "line": f"{k}"}


def part2(paths, steps: int, size: tuple[int, int], batch: int, workers: int, out: Path) -> None:
    from urdn_cli.cameras import create
    from urdn_cli.train.config import build
    from urdn_cli.train.trainer import Trainer, read_metrics
    from urdn_cli.train.training_data import TrainData

    W, H = size
    cam = create("rectilinear", width=W, height=H, fx=0.6 * W, fy=0.6 * W, cx=(W - 1) / 2, cy=(H - 1) / 2,
                 name=f"bench{W}")
    cfg = build("tiny", sets=[f"data.size={W}x{H}", f"data.workers={workers}", "data.cache=false",
                              f"optim.batch_size={batch}", f"optim.max_steps={steps}", "optim.epochs=100",
                              "run.log_every=1", "run.validate=false", "run.sample_every=100000",
                              "run.checkpoint_every=100000", "run.device=cpu", f'data.luts="{out / "luts"}"'])
    data = TrainData(TrainTriplets(paths, 4 * batch * steps, size), cam)
    t = time.perf_counter()
    Trainer(cfg, out / "run", data).run()
    wall = time.perf_counter() - t
    recs = [r for r in read_metrics(out / "run" / "metrics.jsonl") if "data_wait" in r]
    waits = [r["data_wait"] for r in recs[1:]]  # the first step includes the workers' start
    print(f"\nPart 2: CPU training at {W}x{H}, batch {batch}, data.workers={workers}, {torch.get_num_threads()} "
          f"torch threads, {steps} steps in {wall:.1f} s")
    if waits:
        print(f"  share of step time waiting for data (steps 2..{steps}): median {100 * statistics.median(waits):.2f} %"
              f" [min {100 * min(waits):.2f} %, max {100 * max(waits):.2f} %]; first step "
              f"{100 * recs[0]['data_wait']:.1f} %")
        print(f"  images/s (median): {statistics.median(r['img_per_s'] for r in recs[1:]):.2f}")


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--reps", type=int, default=3)
    ap.add_argument("--samples", type=int, default=32)
    ap.add_argument("--batch", type=int, default=4)
    ap.add_argument("--workers", default="1,4")
    ap.add_argument("--train-steps", type=int, default=8)
    ap.add_argument("--train-size", default="192x64", help="WxH of the training run of part 2")
    ap.add_argument("--train-batch", type=int, default=4)
    ap.add_argument("--skip", default="", help="part1 or part2 to leave out")
    a = ap.parse_args()
    cores = len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else os.cpu_count()
    print(f"{cores} usable cores; load average {os.getloadavg()[0]:.2f} at the start")
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        paths = write_frames(tmp, 12)
        kb = statistics.mean(p.stat().st_size for p in paths) / 1024
        print(f"{len(paths)} PNG frames of {SRC[0]}x{SRC[1]}, {kb:.0f} KiB each on average")
        if a.skip != "part1":
            part1(paths, a.samples, [int(w) for w in a.workers.split(",")], a.reps, a.batch)
        if a.skip != "part2":
            W, H = (int(v) for v in a.train_size.lower().split("x"))
            part2(paths, a.train_steps, (W, H), a.train_batch, 2, tmp)
    print(f"load average {os.getloadavg()[0]:.2f} at the end")


if __name__ == "__main__":
    main()
