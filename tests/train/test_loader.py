"""The training DataLoader: DistributedSampler order, per-sample seeds, worker-count independence, resume."""

from __future__ import annotations

import random

import numpy as np
import pytest
import torch

from urdn_cli.train.loader import EpochBatches, TrainLoader, collate, default_workers, resolve_workers


class RandomItems(torch.utils.data.Dataset):
    """Items that draw from all three global RNGs, as augmenting datasets do."""

    def __init__(self, n: int):
        self.n = n

    def __len__(self):
        return self.n

    def __getitem__(self, i):
        return {"index": i, "t": torch.rand(3), "np": torch.tensor(np.random.rand(2)),  # noqa: NPY002
                "py": torch.tensor(random.random()), "mask": torch.ones(1, 2, 2) if i % 5 else torch.zeros(1, 2, 2)}


@pytest.mark.parametrize(("n", "world"), [(10, 1), (10, 3), (9, 3), (7, 2)])
def test_order_is_distributed_samplers(n, world):
    for rank in range(world):
        for epoch in (0, 1, 5):
            ref = torch.utils.data.DistributedSampler(range(n), num_replicas=world, rank=rank, shuffle=True,
                                                      seed=11, drop_last=True)
            ref.set_epoch(epoch)
            s = EpochBatches(n, 2, seed=11, rank=rank, world_size=world)
            assert s.order(epoch) == list(ref)
            assert len(s) == len(ref) // 2


def test_ranks_split_an_epoch_without_overlap():
    orders = [EpochBatches(20, 3, seed=2, rank=r, world_size=4).order(3) for r in range(4)]
    flat = [i for o in orders for i in o]
    assert len(flat) == len(set(flat)) == 20


def _batches(loader, epoch, start=0):
    return [b for b in loader.epoch(epoch, start)]


def _same(a, b):
    assert len(a) == len(b)
    for x, y in zip(a, b, strict=True):
        assert x.keys() == y.keys()
        for k in x:
            assert torch.equal(x[k], y[k]) if torch.is_tensor(x[k]) else x[k] == y[k], k


def test_batches_do_not_depend_on_workers_and_resume_exactly():
    data = RandomItems(12)
    inproc = TrainLoader(data, 2, seed=4, workers=0)
    pooled = TrainLoader(data, 2, seed=4, workers=2, prefetch=3)
    try:
        for epoch in (0, 1):
            a, b = _batches(inproc, epoch), _batches(pooled, epoch)
            assert len(a) == 6
            _same(a, b)
            # an epoch entered at batch 4 (a resumed run) sees batches 4 and 5 exactly
            _same(_batches(pooled, epoch, 4), a[4:])
            _same(_batches(inproc, epoch, 4), a[4:])
        e0, e1 = _batches(inproc, 0), _batches(inproc, 1)
        assert not torch.equal(e0[0]["t"], e1[0]["t"])  # another epoch: other draws
        assert sorted(int(i) for b in e0 for i in b["index"]) == list(range(12))
        # every sample of an epoch has its own seed: no two draws repeat
        rows = [tuple(r.tolist()) for b in e0 for r in b["t"]]
        assert len(set(rows)) == len(rows) == 12
    finally:
        pooled.close()


def test_mask_full_is_decided_on_the_cpu():
    full = collate([{"mask": torch.ones(1, 2, 2)}, {"mask": torch.ones(1, 2, 2)}])
    part = collate([{"mask": torch.ones(1, 2, 2)}, {"mask": torch.zeros(1, 2, 2)}])
    assert full["mask_full"] is True and part["mask_full"] is False
    assert "mask_full" not in collate([{"x": torch.ones(1)}])


def test_worker_defaults():
    assert default_workers(1) == 0 and default_workers(2) == 1 and default_workers(16) == 8
    assert resolve_workers(3) == 3 and resolve_workers(0) == 0
    assert resolve_workers(-1, cached=True) == 0
    assert resolve_workers(-1) == default_workers()


class Jittered(torch.utils.data.Dataset):
    """An analytic scene with Monodepth2's colour augmentation (random: drawn from the global RNG)."""

    def __init__(self, base):
        self.base, self.camera, self.has_odometry = base, base.camera, True

    def __len__(self):
        return len(self.base)

    def __getitem__(self, i):
        from urdn_cli.data.augment import monodepth2_jitter

        item = dict(self.base[i])
        item["color_aug"] = monodepth2_jitter(item["color"])
        return item


@pytest.mark.slow
def test_resume_with_workers_is_bit_exact_and_worker_count_free(tmp_path):
    from tests.analytic import SceneDataset
    from urdn_cli.cameras import create
    from urdn_cli.train.config import build
    from urdn_cli.train.trainer import Trainer, read_metrics
    from urdn_cli.train.training_data import TrainData

    cam = create("rectilinear", width=64, height=32, fx=36.0, fy=36.0, cx=31.5, cy=15.5, name="rect64")
    data = TrainData(Jittered(SceneDataset(cam, n=6, seed=1)), cam)

    def cfg(workers):
        return build("tiny", sets=["batch_size=2", "max_steps=4", "epochs=3", "checkpoint_every=100", "log_every=1",
                                   "sample_every=1000", "validate=false", "data.cache=false", f"data.workers={workers}",
                                   "device=cpu", f'luts="{tmp_path / "luts"}"'])

    a = Trainer(cfg(2), tmp_path / "a", data)
    assert a.run()["steps"] == 4 and a.workers == 2
    Trainer(cfg(2), tmp_path / "b", data).run(stop_after=2)
    Trainer(cfg(2), tmp_path / "b", data, resume=True).run()
    # another worker count gives the same run (each worker computes with one thread; loading in-process,
    # data.workers = 0, computes with the trainer's threads, whose float reductions may round otherwise)
    Trainer(cfg(1), tmp_path / "c", data).run()
    w = {k: torch.load(tmp_path / k / "checkpoints" / "last.pt", weights_only=True)["models"] for k in "abc"}
    for k in ("b", "c"):
        for net in ("depth", "pose"):
            for name, v in w["a"][net].items():
                assert torch.equal(v, w[k][net][name]), (k, net, name)
    la = [r["loss"] for r in read_metrics(tmp_path / "a" / "metrics.jsonl") if "loss" in r]
    lb = [r["loss"] for r in read_metrics(tmp_path / "b" / "metrics.jsonl") if "loss" in r]
    assert la == lb and len(la) == 4
    assert all(0 <= r["data_wait"] <= 1 for r in read_metrics(tmp_path / "a" / "metrics.jsonl") if "loss" in r)


class Broken(RandomItems):
    def __getitem__(self, i):
        from urdn_cli.errors import UserError

        if i == 3:
            raise UserError("cannot decode image (corrupt or not an image)", "/data/x/0000000003.png")
        return super().__getitem__(i)


@pytest.mark.parametrize("workers", [0, 2])
def test_a_sample_that_fails_is_its_one_line_error_in_the_main_process(workers):
    from urdn_cli.errors import UserError

    loader = TrainLoader(Broken(8), 2, seed=0, workers=workers)
    try:
        with pytest.raises(UserError) as e:
            for _ in loader.epoch(0):
                pass
        assert str(e.value) == "/data/x/0000000003.png: cannot decode image (corrupt or not an image)"
    finally:
        loader.close()


_CV2_AFTER_PARENT = """
import cv2, numpy as np, torch
from urdn_cli.train.loader import TrainLoader

class Resized(torch.utils.data.Dataset):
    def __len__(self):
        return 4
    def __getitem__(self, i):
        img = np.full((512, 1392, 3), i, np.uint8)
        return {"x": torch.from_numpy(cv2.resize(img, (608, 224), interpolation=cv2.INTER_AREA))}

# the parent computes with torch's and OpenCV's threads before the workers fork (as the trainer does)
torch.set_num_threads(2)
torch.randn(500, 500) @ torch.randn(500, 500)
cv2.resize(np.zeros((512, 1392, 3), np.uint8), (608, 224), interpolation=cv2.INTER_AREA)
loader = TrainLoader(Resized(), 2, workers=2)
print(sorted(int(v) for b in loader.epoch(0) for v in b["x"][:, 0, 0, 0]))
loader.close()
"""


@pytest.mark.slow  # worker processes / a stereo synthesis: 3-4 s
def test_workers_use_opencv_after_the_parent_has():
    # calling cv2.setNumThreads(1) in a forked worker after the parent computed with torch's and
    # OpenCV's threads hangs the worker (OpenCV 5.1, pthreads): the worker initialiser must not
    import os
    import signal
    import subprocess
    import sys
    from pathlib import Path

    root = Path(__file__).resolve().parents[2]
    proc = subprocess.Popen([sys.executable, "-c", _CV2_AFTER_PARENT], stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            text=True, cwd=root, env={**os.environ, "PYTHONPATH": str(root)}, start_new_session=True)
    try:
        out, err = proc.communicate(timeout=90)
    except subprocess.TimeoutExpired:
        os.killpg(proc.pid, signal.SIGKILL)  # the hung workers too
        proc.communicate()
        pytest.fail("the DataLoader workers hung")
    assert proc.returncode == 0, err[-2000:]
    assert out.split("\n")[-2] == "[0, 1, 2, 3]"
