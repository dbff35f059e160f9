"""What a test run writes (issue 28: at most 2 GB of temporaries). tests/disk.py's ``URDN_TEST_WRITES`` records
each test's bytes written, its own process and the subprocesses it waited for, and ``python -m tests.disk`` sums
them; the tests' trainings are narrow (``model.width = TEST_WIDTH``), so a 4-step run writes tens of MB where the
paper's width writes 1.2 GB. The measured totals are in docs/performance.md ("The test suite")."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

from tests.analytic import SceneDataset
from tests.disk import NARROW, SHIPPED_TINY, TEST_WIDTH, folder_of, io_counters, read_writes, summary
from tests.train.train_cameras import rect64, tiny_config
from urdn_cli.train import config
from urdn_cli.train.trainer import Trainer
from urdn_cli.train.training_data import TrainData

ROOT = Path(__file__).resolve().parents[1]

INNER = '''
import subprocess, sys

def test_writes_three_megabytes(tmp_path):
    (tmp_path / "a.bin").write_bytes(bytes(3_000_000))

def test_a_subprocess_writes_two(tmp_path):
    code = f"open({str(tmp_path / 'b.bin')!r}, 'wb').write(bytes(2_000_000))"
    subprocess.run([sys.executable, "-c", code], check=True)

def test_writes_nothing():
    pass
'''


def test_the_hook_counts_each_tests_writes_and_its_subprocesses(tmp_path):
    """An inner pytest under tests/disk.py with URDN_TEST_WRITES: each test's line holds the bytes it wrote, a
    subprocess's included (/proc/self/io counts the children a process has waited for)."""
    tests = tmp_path / "inner"
    tests.mkdir()
    (tests / "test_inner.py").write_text(INNER)
    report = tmp_path / "writes.tsv"
    env = {**os.environ, "URDN_TEST_WRITES": str(report), "PYTHONPATH": str(ROOT), "TMPDIR": str(tmp_path)}
    env.pop("PYTEST_XDIST_WORKER", None)
    run = subprocess.run([sys.executable, "-m", "pytest", "-q", "-c", str(ROOT / "pyproject.toml"), "--rootdir",
                          str(tests), "-p", "no:cacheprovider", "-p", "no:xdist", "-p", "no:randomly", "-p",
                          "tests.disk", str(tests)], env=env, capture_output=True, text=True, timeout=120)
    assert run.returncode == 0, run.stdout + run.stderr
    rows = {node.split("::")[-1]: (wchar, written) for wchar, written, node in read_writes(report)}
    assert set(rows) == {"test_writes_three_megabytes", "test_a_subprocess_writes_two", "test_writes_nothing"}
    three, two, nothing = (rows[k][0] for k in ("test_writes_three_megabytes", "test_a_subprocess_writes_two",
                                                "test_writes_nothing"))
    assert 3_000_000 <= three < 3_200_000  # the file, plus pytest's own few kB (its report, the tmp_path folders)
    assert 2_000_000 <= two < 2_200_000  # the child's writes, counted in its parent once it was waited for
    assert nothing < 100_000
    text = summary(read_writes(report))
    assert text.splitlines()[0].startswith("3 tests wrote    0.005 GB (wchar)")
    assert folder_of("tests/train/test_a.py::test_b[1]") == "tests/train" and folder_of("tests/test_x.py::t") == "tests"


def test_io_counters_read_proc_self_io():
    before = io_counters()
    assert {"wchar", "write_bytes", "rchar"} <= set(before)
    with open(os.devnull, "wb") as out:
        out.write(bytes(1_000_000))
    assert io_counters()["wchar"] - before["wchar"] >= 1_000_000
    assert io_counters(Path("/nonexistent/io")) == {}


def test_the_tests_tiny_preset_is_narrow_and_the_shipped_one_is_not():
    assert config.build("tiny").model.width == TEST_WIDTH == 0.125 and NARROW == "model.width=0.125"
    assert "width" not in SHIPPED_TINY.get("model", {}) and config.TrainConfig().model.width == 1.0


def test_torchs_compiler_cache_is_in_the_runs_base_folder(tmp_path_factory):
    """torch._inductor makes its cache folder in $TMPDIR (an empty ``torchinductor_root`` stayed after a run);
    under pytest it is in the base folder, which a passing run removes."""
    base = tmp_path_factory.getbasetemp().resolve()
    cache = Path(os.environ["TORCHINDUCTOR_CACHE_DIR"]).resolve()
    assert cache.name == "torchinductor" and cache.parent in (base, base.parent), (cache, base)  # xdist: its parent


@pytest.mark.full_width
def test_a_full_width_test_sees_the_preset_as_it_ships():
    assert config.build("tiny").model.width == 1.0


@pytest.mark.slow
def test_a_four_step_training_of_the_tests_writes_tens_of_megabytes(tmp_path):
    """The budget's unit: a 4-step run of the tests' tiny preset (last.pt written twice, epoch_001.pt, model.pt)
    writes about 20 MB (measured 20.1 MB), where the paper's width writes 1.2 GB (last.pt alone 480 MB)."""
    cam = rect64()
    before = io_counters()["wchar"]
    Trainer(tiny_config(tmp_path / "luts"), tmp_path / "run", TrainData(SceneDataset(cam, n=6, seed=1), cam)).run()
    written = io_counters()["wchar"] - before
    last = (tmp_path / "run" / "checkpoints" / "last.pt").stat().st_size
    assert 5e6 < last < 10e6, last  # 474k weights: depth, pose, and the optimiser's three buffers of each
    assert 10e6 < written < 30e6, written
