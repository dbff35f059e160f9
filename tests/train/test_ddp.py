"""DistributedDataParallel with 2 CPU processes (gloo) under torchrun."""

from __future__ import annotations

import json
import textwrap

import pytest
import torch

from tests.train.torchrun import assert_replicas_equal, run_two_ranks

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


@pytest.mark.slow  # 23 s measured on the busy 2-core machine
def test_two_process_ddp_keeps_replicas_in_sync(tmp_path):
    s0, s1 = run_two_ranks(SCRIPT, tmp_path, "ddp_run.py")
    # ... and the run destroyed the process group it created (ddp.cleanup)
    assert s0 == {"steps": 2, "world": 2, "main": True, "group_left": False}
    assert s1 == {"steps": 2, "world": 2, "main": False, "group_left": False}
    assert_replicas_equal(tmp_path)
    # the replicas trained (not just sat at the initial weights) and rank 0 alone logged
    ck = torch.load(tmp_path / "run" / "checkpoints" / "last.pt", weights_only=True)
    assert ck["step"] == 2
    lines = [json.loads(x) for x in (tmp_path / "run" / "metrics.jsonl").read_text().splitlines()]
    assert [r["step"] for r in lines] == [1, 2]
    assert int(ck["optimizer"]["inner"]["state"][0]["step"]) == 2  # two real optimiser steps, none skipped
    assert ck["counters"]["skipped_steps"] == 0
