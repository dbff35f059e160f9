"""A run killed with SIGKILL resumes cleanly: the checkpoint is whole, the run finishes, weights match."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import pytest
import torch

ROOT = str(Path(__file__).resolve().parents[2])
SCRIPT = textwrap.dedent(
    """
    import sys
    from tests.analytic import SceneDataset
    from tests.disk import NARROW
    from tests.train.train_cameras import rect64, tiny_config
    from urdn_cli.train.trainer import Trainer
    from urdn_cli.train.training_data import TrainData

    out, resume = sys.argv[1], sys.argv[2] == "1"
    cam = rect64()
    cfg = tiny_config(f"{out}/luts", "checkpoint_every=1", NARROW)  # a narrow network (tests/disk.py)
    Trainer(cfg, out + "/run", TrainData(SceneDataset(cam, n=6, seed=1), cam), resume=resume).run()
    """
)


@pytest.mark.slow  # 47 s measured on the busy 2-core machine
def test_sigkill_then_resume(tmp_path):
    script = tmp_path / "run.py"
    script.write_text(SCRIPT)
    env = {**os.environ, "OMP_NUM_THREADS": "1", "PYTHONPATH": ROOT}  # the script imports tests.analytic
    ref = tmp_path / "ref"
    subprocess.run([sys.executable, str(script), str(ref), "0"], env=env, check=True, timeout=300)
    killed = tmp_path / "killed"
    proc = subprocess.Popen([sys.executable, str(script), str(killed), "0"], env=env)
    last = killed / "run" / "checkpoints" / "last.pt"
    deadline = time.time() + 300
    while not last.exists() and time.time() < deadline and proc.poll() is None:
        time.sleep(0.05)
    time.sleep(0.3)  # mid-way through the next step (or its checkpoint write)
    proc.send_signal(signal.SIGKILL)
    proc.wait()
    assert last.exists()
    ck = torch.load(last, weights_only=True)  # whole, never truncated
    assert 1 <= ck["step"] <= 4
    # a temporary file from the killed write may remain; the resumed run is unaffected by it
    subprocess.run([sys.executable, str(script), str(killed), "1"], env=env, check=True, timeout=300)
    a = torch.load(ref / "run" / "checkpoints" / "last.pt", weights_only=True)
    b = torch.load(last, weights_only=True)
    assert a["step"] == b["step"] == 4
    for k, v in a["models"]["depth"].items():
        assert torch.equal(v, b["models"]["depth"][k]), k
    for k, v in a["models"]["pose"].items():
        assert torch.equal(v, b["models"]["pose"][k]), k
    assert not [p.name for p in last.parent.iterdir() if p.name.startswith(".")]  # killed temporaries removed
