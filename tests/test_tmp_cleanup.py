"""A test run cleans up as it goes (issue 28): pyproject.toml's tmp_path_retention_policy = "failed" makes pytest
remove a passed test's tmp_path at its teardown (so the peak is the tests running at once plus module-scoped
fixtures, not the ~24 GB a full run writes), keep a failed test's for debugging, and remove the whole base folder
when every test passed; tests/disk.py removes a module fixture's folders when its module is done (kept when a test
there failed). An inner pytest session under this project's ini and that plugin, in a private $TMPDIR, shows it."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]

INNER = '''
import pytest

@pytest.fixture(scope="session")
def everyone(tmp_path_factory):
    d = tmp_path_factory.mktemp("everyone")
    (d / "all.bin").write_bytes(bytes(10))
    (d.parent / "everyone.txt").write_text(str(d))
    return d

@pytest.fixture(scope="module")
def shared(tmp_path_factory, everyone):  # the session fixture, first set up inside this one, keeps its folder
    d = tmp_path_factory.mktemp("shared")
    (d / "data.bin").write_bytes(bytes(1000))
    (d.parent / "shared.txt").write_text(str(d))
    return d

def test_passes(tmp_path, shared):
    (tmp_path / "last.pt").write_bytes(bytes(100_000))
    (tmp_path.parent / "passed.txt").write_text(str(tmp_path))

def test_passes_after(tmp_path, shared):  # runs after test_passes' teardown: its folder is gone by now
    import pathlib
    first = pathlib.Path((tmp_path.parent / "passed.txt").read_text())
    assert not first.exists(), first
    assert (shared / "data.bin").stat().st_size == 1000  # module-scoped: kept while the module runs

def test_fails(tmp_path, shared):
    (tmp_path / "kept.bin").write_bytes(bytes(10))
    assert FAILS
'''

LATER = '''
import pathlib

def test_later(tmp_path):  # the earlier module's fixture folder went with its module, unless a test there failed
    shared = pathlib.Path((tmp_path.parent / "shared.txt").read_text())
    assert shared.exists() == KEPT, shared
    assert (pathlib.Path((tmp_path.parent / "everyone.txt").read_text()) / "all.bin").exists()
'''


def _inner(tmp_path: Path, fails: bool, *args: str) -> subprocess.CompletedProcess:
    tests = tmp_path / "inner"
    tests.mkdir(exist_ok=True)
    (tests / "test_inner.py").write_text(INNER.replace("FAILS", "False" if fails else "True"))
    (tests / "test_later.py").write_text(LATER.replace("KEPT", str(fails)))
    private = tmp_path / "tmpdir"
    private.mkdir(exist_ok=True)
    env = {**os.environ, "TMPDIR": str(private), "PYTHONPATH": str(ROOT)}
    env.pop("PYTEST_XDIST_WORKER", None)
    env.pop("URDN_TEST_DISK", None)
    cmd = [sys.executable, "-m", "pytest", "-c", str(ROOT / "pyproject.toml"), "--rootdir", str(tests),
           "-p", "no:cacheprovider", "-p", "no:xdist", "-p", "no:randomly", "-p", "tests.disk", str(tests), *args]
    return subprocess.run(cmd, env=env, capture_output=True, text=True, timeout=120)


def _files(folder: Path) -> list[str]:
    return sorted(str(p.relative_to(folder)) for p in folder.rglob("*") if p.is_file())


def test_a_run_that_passes_leaves_nothing_in_tmpdir(tmp_path):
    run = _inner(tmp_path, False)
    assert run.returncode == 0, run.stdout + run.stderr
    assert "4 passed" in run.stdout
    assert _files(tmp_path / "tmpdir") == []  # tmp_path folders, the module's folder, the base folder: all gone


def test_a_failed_test_keeps_its_folder_and_a_passed_one_does_not(tmp_path):
    base = tmp_path / "base"
    run = _inner(tmp_path, True, "--basetemp", str(base))
    assert run.returncode == 1, run.stdout + run.stderr
    assert "1 failed, 3 passed" in run.stdout
    kept = _files(base)
    assert [f for f in kept if f.endswith(".bin") or f.endswith(".pt")] == [
        "everyone0/all.bin", "shared0/data.bin", "test_fails0/kept.bin"]  # test_passes' 100 kB last.pt is gone
