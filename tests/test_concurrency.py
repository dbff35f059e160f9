"""Real processes: two writers to one output give one success and one exit 2 (and a valid result);
a SIGKILL at a random point of bake, synth, calib convert --plot and train, then a second run, leaves
no temporary behind. Kill points come from a seeded RNG (printed, so a failure can be replayed)."""

from __future__ import annotations

import os
import random
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from urdn_cli import lut
from urdn_cli.nets.checkpoint import load_checkpoint

from .disk import NARROW
from .lut.fixtures import kitti02

pytestmark = pytest.mark.slow
ENV = {**os.environ, "OMP_NUM_THREADS": "1", "MPLBACKEND": "Agg"}
SEED = int(os.environ.get("URDN_KILL_SEED", "14"))


def urdn(*args) -> list[str]:
    return [sys.executable, "-m", "urdn_cli", *map(str, args)]


def both(a: list[str], b: list[str], cwd: Path) -> list[subprocess.CompletedProcess]:
    """Run two commands at the same time; their results in start order."""
    procs = [subprocess.Popen(c, cwd=cwd, env=ENV, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
             for c in (a, b)]
    out = []
    for p in procs:
        so, se = p.communicate(timeout=600)
        out.append(subprocess.CompletedProcess(p.args, p.returncode, so, se))
    return out


def one_success_one_refusal(results, *reasons: str) -> None:
    codes = sorted(r.returncode for r in results)
    assert codes == [0, 2], [(r.returncode, r.stderr[-400:]) for r in results]
    err = next(r for r in results if r.returncode == 2).stderr.strip().splitlines()
    assert len(err) == 1 and any(x in err[0] for x in reasons), err


def leftovers(folder: Path) -> list[str]:
    """Hidden files and folders anywhere under ``folder`` (temporaries, partials, lock files)."""
    return sorted(str(p.relative_to(folder)) for p in folder.rglob(".*"))


def killed_at(cmd: list[str], cwd: Path, delay: float) -> int:
    p = subprocess.Popen(cmd, cwd=cwd, env=ENV, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    time.sleep(delay)
    p.send_signal(signal.SIGKILL)
    return p.wait()


@pytest.fixture(scope="module")
def calib(tmp_path_factory) -> Path:
    path = tmp_path_factory.mktemp("calib") / "kitti.yaml"
    path.write_text(kitti02().to_yaml())
    return path


@pytest.fixture(scope="module")
def dataset(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("data") / "d"
    subprocess.run(urdn("synth", out, "--size", "128x48", "--sequences", "2", "--frames", "4",
                        "--lidar-step", "0.72"), env=ENV, check=True, capture_output=True, timeout=600)
    return out


def _train_cmd(data: Path, run: Path, *extra) -> list[str]:
    return urdn("train", "--preset", "tiny", "--data", data, "--run-dir", run, "--quiet", "--set", "data.size=64x32",
                "--set", "optim.batch_size=2", "--set", "optim.max_steps=2", "--set", "run.validate=false",
                "--set", "run.log_every=1", "--set", NARROW, *extra)  # a narrow network (tests/disk.py)


# ---------------------------------------------------------------- two writers
def test_two_bakes_to_one_table(tmp_path, calib):
    out = tmp_path / "t.h5"
    cmd = urdn("lut", "bake", "--calib", calib, "--size", "608x224", "--out", out)
    one_success_one_refusal(both(cmd, cmd, tmp_path), "another urdn process is writing this table", "already exists")
    assert lut.load(out, expect=kitti02(), size=(608, 224)).num_scales == 4
    assert leftovers(tmp_path) == []


def test_two_syntheses_to_one_folder(tmp_path):
    out = tmp_path / "d"
    cmd = urdn("synth", out, "--size", "128x48", "--sequences", "1", "--frames", "3")
    one_success_one_refusal(both(cmd, cmd, tmp_path), "another urdn process is writing this dataset folder",
                            "output exists")
    assert (out / "splits" / "eigen_zhou" / "train_files.txt").is_file() or any(out.rglob("*_files.txt"))
    assert leftovers(tmp_path) == []


def test_two_trainings_into_one_run_folder(tmp_path, dataset):
    run = tmp_path / "run"
    cmd = _train_cmd(dataset, run)
    one_success_one_refusal(both(cmd, cmd, tmp_path), "another urdn process is writing this run folder",
                            "already holds a run")
    assert load_checkpoint(run / "checkpoints" / "last.pt").step == 2
    steps = [line for line in (run / "metrics.jsonl").read_text().splitlines() if '"step"' in line]
    assert len(steps) == 2  # one run's lines, not two interleaved
    assert leftovers(tmp_path) == []


# ---------------------------------------------------------------- SIGKILL, then a second run
def test_bake_killed_then_rebaked(tmp_path, calib):
    rng = random.Random(SEED)
    out = tmp_path / "t.h5"
    cmd = urdn("lut", "bake", "--calib", calib, "--size", "1216x448", "--out", out, "--force")
    delay = rng.uniform(1.5, 5.0)
    killed_at(cmd, tmp_path, delay)
    subprocess.run(cmd, cwd=tmp_path, env=ENV, check=True, capture_output=True, timeout=600)
    assert leftovers(tmp_path) == [], f"seed {SEED}, kill after {delay:.2f} s"
    assert lut.load(out).size == (1216, 448)


def test_synth_killed_then_run_again(tmp_path):
    rng = random.Random(SEED + 1)
    out = tmp_path / "d"
    cmd = urdn("synth", out, "--size", "256x96", "--sequences", "2", "--frames", "6")
    delay = rng.uniform(1.5, 4.0)
    killed_at(cmd, tmp_path, delay)
    r = subprocess.run(cmd, cwd=tmp_path, env=ENV, capture_output=True, text=True, timeout=600)
    assert r.returncode == 0 or "output exists" in r.stderr, r.stderr  # the first may have finished
    assert leftovers(tmp_path) == [], f"seed {SEED + 1}, kill after {delay:.2f} s"


def test_convert_plot_killed_then_run_again(tmp_path, calib):
    rng = random.Random(SEED + 2)
    cmd = urdn("calib", "convert", calib, "--to", "kannala_brandt", "--out", tmp_path / "kb.yaml",
               "--plot", tmp_path / "kb.png")
    delay = rng.uniform(0.5, 3.0)
    killed_at(cmd, tmp_path, delay)
    subprocess.run(cmd, cwd=tmp_path, env=ENV, check=True, capture_output=True, timeout=600)
    assert leftovers(tmp_path) == [], f"seed {SEED + 2}, kill after {delay:.2f} s"
    assert (tmp_path / "kb.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_train_killed_then_resumed(tmp_path, dataset):
    rng = random.Random(SEED + 3)
    run = tmp_path / "run"
    cmd = _train_cmd(dataset, run, "--set", "run.checkpoint_every=1")  # kills during checkpoint writes too
    delay = rng.uniform(4.0, 12.0)
    killed_at(cmd, tmp_path, delay)
    again = cmd + (["--resume"] if (run / "checkpoints" / "last.pt").exists() else [])
    r = subprocess.run(again, cwd=tmp_path, env=ENV, capture_output=True, text=True, timeout=600)
    assert r.returncode == 0, r.stderr
    assert leftovers(tmp_path) == [], f"seed {SEED + 3}, kill after {delay:.2f} s"
    assert load_checkpoint(run / "checkpoints" / "last.pt").step == 2
