"""``data.sampler = camera`` under DistributedDataParallel: two processes, two calibrations of unequal
sample counts; each rank trains on its share of the one weighted epoch and the replicas stay equal."""

from __future__ import annotations

import textwrap

import pytest

from tests.train.torchrun import assert_replicas_equal, run_two_ranks
from urdn_cli.train.camera_sampler import camera_weights
from urdn_cli.train.loader import EpochBatches

CALIBS = [0] * 6 + [1] * 2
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
    a, b = pin_and_bc()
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


@pytest.mark.slow  # two processes, two steps (~50 s measured on the busy 2-core machine)
def test_two_ranks_share_one_camera_balanced_epoch(tmp_path):
    runs = run_two_ranks(SCRIPT, tmp_path, "ddp_camera.py")
    seed, w = runs[0]["seed"], camera_weights(CALIBS)
    for r, s in enumerate(runs):
        assert (s["steps"], s["world"], s["skipped"]) == (2, 2, 0)
        # rank r trained on every other draw of the one weighted epoch (2 batches of 2 per rank)
        assert s["seen"] == EpochBatches(8, 2, seed, r, 2, weights=w).order(0)
    whole = EpochBatches(8, 2, seed, weights=w).order(0)
    assert runs[0]["seen"] + runs[1]["seen"] == whole[0::2] + whole[1::2]
    assert whole != EpochBatches(8, 2, seed).order(0)  # not the uniform permutation
    assert_replicas_equal(tmp_path)
