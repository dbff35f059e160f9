"""DistributedDataParallel with 2 CPU processes (gloo) under torchrun."""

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
    from tests.analytic import SceneDataset
    from tests.disk import NARROW
    from tests.train.train_cameras import rect64, tiny_config
    from urdn_cli.train.trainer import Trainer
    from urdn_cli.train.training_data import TrainData

    out = sys.argv[1]
    cam = rect64()
    cfg = tiny_config(f"{out}/luts", "max_steps=2", "epochs=2", NARROW)  # a narrow network (tests/disk.py)
    tr = Trainer(cfg, out + "/run", TrainData(SceneDataset(cam, n=4, seed=2), cam))
    res = tr.run()
    rank = int(os.environ["RANK"])
    w = {k: v for k, v in tr.depth.state_dict().items()}
    torch.save(w, f"{out}/weights_{rank}.pt")
    with open(f"{out}/summary_{rank}.json", "w") as f:
        json.dump({"steps": res["steps"], "world": tr.dist.world_size, "main": tr.dist.is_main,
                   "group_left": torch.distributed.is_initialized()}, f)
    """
)


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@pytest.mark.slow  # 23 s measured on the busy 2-core machine
def test_two_process_ddp_keeps_replicas_in_sync(tmp_path):
    script = tmp_path / "ddp_run.py"
    script.write_text(SCRIPT)
    (tmp_path / "tmp").mkdir()  # torchrun's torchelastic_* log folder goes here, not for ever in $TMPDIR
    env = {**os.environ, "OMP_NUM_THREADS": "1", "PYTHONPATH": ROOT,  # the script imports tests.analytic
           "TMPDIR": str(tmp_path / "tmp")}
    cmd = [
        sys.executable,
        "-m",
        "torch.distributed.run",
        "--nproc_per_node",
        "2",
        "--master_port",
        str(_free_port()),
        str(script),
        str(tmp_path),
    ]
    proc = subprocess.run(cmd, env=env, capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr[-3000:]
    s0 = json.loads((tmp_path / "summary_0.json").read_text())
    s1 = json.loads((tmp_path / "summary_1.json").read_text())
    # ... and the run destroyed the process group it created (ddp.cleanup)
    assert s0 == {"steps": 2, "world": 2, "main": True, "group_left": False}
    assert s1 == {"steps": 2, "world": 2, "main": False, "group_left": False}
    w0 = torch.load(tmp_path / "weights_0.pt")
    w1 = torch.load(tmp_path / "weights_1.pt")
    for k in w0:
        if "running" in k or "num_batches" in k:  # BN statistics are per replica (not synchronised)
            continue
        torch.testing.assert_close(w0[k], w1[k], rtol=0, atol=1e-6, msg=k)
    # the replicas trained (not just sat at the initial weights) and rank 0 alone logged
    ck = torch.load(tmp_path / "run" / "checkpoints" / "last.pt", weights_only=True)
    assert ck["step"] == 2
    lines = [json.loads(x) for x in (tmp_path / "run" / "metrics.jsonl").read_text().splitlines()]
    assert [r["step"] for r in lines] == [1, 2]
    assert int(ck["optimizer"]["inner"]["state"][0]["step"]) == 2  # two real optimiser steps, none skipped
    assert ck["counters"]["skipped_steps"] == 0
