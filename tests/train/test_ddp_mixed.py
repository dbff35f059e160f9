"""DistributedDataParallel with mixed batches: two calibrations (two lens models) in every batch, 2 processes."""

from __future__ import annotations

import textwrap

import pytest
import torch

from tests.train.torchrun import assert_replicas_equal, run_two_ranks

SCRIPT = textwrap.dedent(
    """
    import json, os, sys
    import torch
    from tests.train.train_cameras import pin_and_bc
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
    a, b = pin_and_bc()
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


@pytest.mark.slow
def test_two_process_ddp_with_two_calibrations_per_batch(tmp_path):
    for s in run_two_ranks(SCRIPT, tmp_path, "ddp_mixed.py"):
        assert s == {"steps": 2, "world": 2, "tables": 2, "skipped": 0}
    assert_replicas_equal(tmp_path)
    ck = torch.load(tmp_path / "run" / "checkpoints" / "last.pt", weights_only=True)
    assert [c["name"] for c in ck["cameras"]] == ["pin", "bc"] and ck["camera"]["name"] == "pin"
