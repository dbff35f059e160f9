"""DistributedDataParallel with mixed batches: two calibrations (two lens models) in every batch, 2 processes."""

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

ROOT = str(Path(__file__).resolve().parents[2])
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

    class Mixed(torch.utils.data.Dataset):
        # items alternate between the two cameras; each carries its calibration index
        def __init__(self, parts):
            self.parts, self.has_odometry = parts, True
        def __len__(self):
            return sum(len(p) for p in self.parts)
        def __getitem__(self, i):
            k = i % len(self.parts)
            item = dict(self.parts[k][i // len(self.parts)])
            item["calib"] = k
            return item

    out = sys.argv[1]
    a = create("rectilinear", width=64, height=32, fx=36.0, fy=36.0, cx=31.5, cy=15.5, name="pin")
    b = create("brown_conrady", width=64, height=32, fx=38.0, fy=38.0, cx=32.5, cy=15.0, k1=-0.3, k2=0.1,
               p1=0.0, p2=0.0, k3=0.0, name="bc")
    cfg = build("tiny", sets=["batch_size=2", "max_steps=2", "epochs=2", "log_every=1", "validate=false",
                              "sample_every=1000", f'luts="{out}/luts"', NARROW])  # narrow: tests/disk.py
    data = Mixed([SceneDataset(a, n=4, seed=2), SceneDataset(b, n=4, seed=3)])
    tr = Trainer(cfg, out + "/run", TrainData(data, a, cameras=[a, b]))
    res = tr.run()
    rank = int(os.environ["RANK"])
    torch.save(dict(tr.depth.state_dict()), f"{out}/weights_{rank}.pt")
    with open(f"{out}/summary_{rank}.json", "w") as f:
        json.dump({"steps": res["steps"], "world": tr.dist.world_size, "tables": len(tr.bank),
                   "skipped": res["skipped_steps"]}, f)
    """
)


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@pytest.mark.slow
def test_two_process_ddp_with_two_calibrations_per_batch(tmp_path):
    script = tmp_path / "ddp_mixed.py"
    script.write_text(SCRIPT)
    (tmp_path / "tmp").mkdir()  # torchrun's torchelastic_* log folder goes here, not for ever in $TMPDIR
    env = {**os.environ, "OMP_NUM_THREADS": "1", "PYTHONPATH": ROOT,  # the script imports tests.analytic
           "TMPDIR": str(tmp_path / "tmp")}
    cmd = [sys.executable, "-m", "torch.distributed.run", "--nproc_per_node", "2", "--master_port",
           str(_free_port()), str(script), str(tmp_path)]
    proc = subprocess.run(cmd, env=env, capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr[-3000:]
    for r in (0, 1):
        s = json.loads((tmp_path / f"summary_{r}.json").read_text())
        assert s == {"steps": 2, "world": 2, "tables": 2, "skipped": 0}
    w0, w1 = torch.load(tmp_path / "weights_0.pt"), torch.load(tmp_path / "weights_1.pt")
    for k in w0:
        if "running" in k or "num_batches" in k:  # BN statistics are per replica
            continue
        torch.testing.assert_close(w0[k], w1[k], rtol=0, atol=1e-6, msg=k)
    ck = torch.load(tmp_path / "run" / "checkpoints" / "last.pt", weights_only=True)
    assert [c["name"] for c in ck["cameras"]] == ["pin", "bc"] and ck["camera"]["name"] == "pin"
