"""Running a test script under ``torchrun`` on two CPU processes, and checking the replicas agree.

Used by the DDP tests (``test_ddp.py``, ``test_ddp_mixed.py``, ``test_zoo_ddp.py``). Each script gets the
test's folder as its one argument and writes ``weights_<rank>.pt`` and ``summary_<rank>.json`` there.
"""

from __future__ import annotations

import json
import os
import socket
import subprocess
import sys
from pathlib import Path

import torch

ROOT = str(Path(__file__).resolve().parents[2])


def free_port() -> int:
    """A free local TCP port for the rendezvous."""
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def run_two_ranks(source: str, folder: Path, name: str) -> list[dict]:
    """Write ``source`` to ``folder/name`` and run it on 2 processes; the two ranks' summaries.

    One torch thread per process; ``tests`` importable; torchrun's ``torchelastic_*`` log folder goes
    inside ``folder``, not for ever in ``$TMPDIR``. Asserts the run exits 0.
    """
    script = folder / name
    script.write_text(source)
    (folder / "tmp").mkdir()
    env = {**os.environ, "OMP_NUM_THREADS": "1", "PYTHONPATH": ROOT, "TMPDIR": str(folder / "tmp")}
    cmd = [sys.executable, "-m", "torch.distributed.run", "--nproc_per_node", "2", "--master_port",
           str(free_port()), str(script), str(folder)]
    proc = subprocess.run(cmd, env=env, capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr[-3000:]
    return [json.loads((folder / f"summary_{r}.json").read_text()) for r in (0, 1)]


def assert_replicas_equal(folder: Path) -> None:
    """The two ranks' saved weights agree to 1e-6, BN statistics aside (they are per replica)."""
    w0, w1 = torch.load(folder / "weights_0.pt"), torch.load(folder / "weights_1.pt")
    for k in w0:
        if "running" in k or "num_batches" in k:
            continue
        torch.testing.assert_close(w0[k], w1[k], rtol=0, atol=1e-6, msg=k)
