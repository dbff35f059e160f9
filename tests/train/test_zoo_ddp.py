"""``data.sampler = camera`` under DistributedDataParallel: two processes, two calibrations of unequal
sample counts; each rank trains on its share of the one weighted epoch and the replicas stay equal."""

from __future__ import annotations

import json
import os
import socket
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest
import torch

from urdn_cli.train.camera_sampler import camera_weights
from urdn_cli.train.loader import EpochBatches

ROOT = str(Path(__file__).resolve().parents[2])
CALIBS = [0] * 6 + [1] * 2
SCRIPT = textwrap.dedent(
    """
    import json, os, sys
    import torch
    from urdn_cli.cameras import create
    from tests.analytic import SceneDataset
    from tests.disk import NARROW
    from urdn_cli.train.config import build
    from urdn_cli.train.trainer import Trainer
    from urdn_cli.train.training_data import TrainData

    class Unequal(torch.utils.data.Dataset):
        # six samples of camera 0, then two of camera 1; records every index it is asked for
        def __init__(self, a, b):
            self.parts, self.has_odometry, self.seen = [a, b], True, []
        def __len__(self):
            return len(self.parts[0]) + len(self.parts[1])
        def sample_calibrations(self):
            return [0] * len(self.parts[0]) + [1] * len(self.parts[1])
        def __getitem__(self, i):
            self.seen.append(i)
            k = int(i >= len(self.parts[0]))
            item = dict(self.parts[k][i - k * len(self.parts[0])])
            item["calib"] = k
            return item

    out = sys.argv[1]
    a = create("rectilinear", width=64, height=32, fx=36.0, fy=36.0, cx=31.5, cy=15.5, name="pin")
    b = create("brown_conrady", width=64, height=32, fx=38.0, fy=38.0, cx=32.5, cy=15.0, k1=-0.3, k2=0.1,
               p1=0.0, p2=0.0, k3=0.0, name="bc")
    cfg = build("tiny", sets=["batch_size=2", "max_steps=2", "epochs=2", "log_every=1", "validate=false",
                              "sample_every=1000", "data.workers=0", "data.cache=false", "data.sampler=camera",
                              f'luts="{out}/luts"', NARROW])  # a narrow network (tests/disk.py)
    data = Unequal(SceneDataset(a, n=6, seed=2), SceneDataset(b, n=2, seed=3))
    tr = Trainer(cfg, out + "/run", TrainData(data, a, cameras=[a, b]))
    res = tr.run()
    rank = int(os.environ["RANK"])
    torch.save(dict(tr.depth.state_dict()), f"{out}/weights_{rank}.pt")
    with open(f"{out}/summary_{rank}.json", "w") as f:
        json.dump({"steps": res["steps"], "world": tr.dist.world_size, "seen": data.seen, "seed": cfg.run.seed,
                   "skipped": res["skipped_steps"]}, f)
    """
)


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@pytest.mark.slow  # two processes, two steps (~50 s measured on the busy 2-core machine)
def test_two_ranks_share_one_camera_balanced_epoch(tmp_path):
    script = tmp_path / "ddp_camera.py"
    script.write_text(SCRIPT)
    (tmp_path / "tmp").mkdir()  # torchrun's torchelastic_* log folder goes here, not for ever in $TMPDIR
    env = {**os.environ, "OMP_NUM_THREADS": "1", "PYTHONPATH": ROOT, "TMPDIR": str(tmp_path / "tmp")}
    cmd = [sys.executable, "-m", "torch.distributed.run", "--nproc_per_node", "2", "--master_port",
           str(_free_port()), str(script), str(tmp_path)]
    proc = subprocess.run(cmd, env=env, capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr[-3000:]
    runs = [json.loads((tmp_path / f"summary_{r}.json").read_text()) for r in (0, 1)]
    seed, w = runs[0]["seed"], camera_weights(CALIBS)
    for r, s in enumerate(runs):
        assert (s["steps"], s["world"], s["skipped"]) == (2, 2, 0)
        # rank r trained on every other draw of the one weighted epoch (2 batches of 2 per rank)
        assert s["seen"] == EpochBatches(8, 2, seed, r, 2, weights=w).order(0)
    whole = EpochBatches(8, 2, seed, weights=w).order(0)
    assert runs[0]["seen"] + runs[1]["seen"] == whole[0::2] + whole[1::2]
    assert whole != EpochBatches(8, 2, seed).order(0)  # not the uniform permutation
    w0, w1 = torch.load(tmp_path / "weights_0.pt"), torch.load(tmp_path / "weights_1.pt")
    for k in w0:
        if "running" in k or "num_batches" in k:  # BN statistics are per replica
            continue
        torch.testing.assert_close(w0[k], w1[k], rtol=0, atol=1e-6, msg=k)
