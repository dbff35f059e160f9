"""Test-run disk use (issue 28), a pytest plugin that tests/conftest.py takes in.

Narrow networks: from collection on, the ``tiny`` preset also sets ``model.width = TEST_WIDTH`` (0.125: stages of
8/16/32/64 channels, 1/60 of the weights; a 4-step run writes 20 MB, its ``last.pt`` 8 MB, where the paper's
width writes 1.2 GB, ``last.pt`` 480 MB), so the trainings and checkpoints of tests that do not test the network
itself are small. A test marked ``full_width``
sees the preset as it ships; a test that runs a training in a subprocess passes ``model.width`` itself
(``NARROW``). Width 1 stays tested: tests/nets/test_camera_input.py holds its weights and outputs, and
``python -m tests.train.fingerprint`` (outside pytest) trains it.

Nothing in ``$TMPDIR``: torch's compiler cache (``torchinductor_<user>``, made when an export imports it) goes
in the run's base folder (``TORCHINDUCTOR_CACHE_DIR``), which a passing run removes.

Function level: pyproject.toml's ``tmp_path_retention_policy = "failed"`` makes pytest itself remove a passed
test's ``tmp_path`` at its teardown, keep a failed test's, and remove the whole base folder at the end of a run
where every test passed (tests/test_tmp_cleanup.py shows all three).

Module level (this plugin): the folders a module-, class- or package-scoped fixture makes with
``tmp_path_factory.mktemp`` are removed when that fixture is torn down (its module finished) unless a test under
it failed, so a run's peak is the tests running at once plus the module fixtures in use, not every module's
fixtures until the run ends (test_checkpoint.py's alone were 1.8 GB).

Measurement: ``URDN_TEST_DISK=FILE`` appends, for each test, just before its teardown, the bytes under its
``tmp_path`` and under its worker's whole base folder, and the test's id (tab-separated).
``URDN_TEST_WRITES=FILE`` appends, for each test, the bytes its worker process wrote while the test ran (set-up,
call and teardown, its module fixtures' set-up included): ``wchar`` (bytes passed to write(2) and the like) and
``write_bytes`` (bytes sent to the storage layer) from ``/proc/self/io``, which counts the worker's threads and the
child processes it has waited for (subprocesses, torchrun, DataLoader workers), then the test's id (tab-separated).
``python -m tests.disk FILE`` sums such a file: the total, per test folder, and the top writers.
"""

from __future__ import annotations

import os
import shutil
from pathlib import Path

import pytest

from urdn_cli.train import config as _config

#: the tests' ``model.width``, and the ``--set`` item that gives it to a training in a subprocess
TEST_WIDTH = 0.125
NARROW = f"model.width={TEST_WIDTH}"
SHIPPED_TINY = _config.PRESETS["tiny"]

_DISK_REPORT = os.environ.get("URDN_TEST_DISK")
_WRITES_REPORT = os.environ.get("URDN_TEST_WRITES")
_IO = Path("/proc/self/io")
_SCOPES = ("module", "class", "package")
_made: dict[int, list[Path]] = {}  # id(fixturedef) -> the folders its setup made in the base folder
_claimed: set[str] = set()
_failed: list[str] = []  # node ids of failed tests


def _bytes_under(path) -> int:
    total = 0
    for root, _dirs, files in os.walk(path):
        for name in files:
            try:
                total += os.lstat(os.path.join(root, name)).st_size
            except OSError:
                pass
    return total


def _base(config) -> Path:
    return config._tmp_path_factory.getbasetemp()


@pytest.hookimpl(trylast=True)  # after pytest's own tmpdir plugin: its base folder exists
def pytest_configure(config):
    config.addinivalue_line("markers", "full_width: trains or checks the paper's full-width network (the tiny "
                                       "preset as it ships, model.width = 1)")
    _config.PRESETS["tiny"] = {**SHIPPED_TINY, "model": {**SHIPPED_TINY.get("model", {}), "width": TEST_WIDTH}}
    factory = getattr(config, "_tmp_path_factory", None)
    if factory is not None:  # torch's compiler cache (an export imports it) in the base folder, not in $TMPDIR
        os.environ.setdefault("TORCHINDUCTOR_CACHE_DIR", str(factory.getbasetemp() / "torchinductor"))


def pytest_unconfigure(config):
    _config.PRESETS["tiny"] = SHIPPED_TINY


@pytest.fixture(autouse=True)
def shipped_tiny_when_full_width(request, monkeypatch):
    """A test marked ``full_width`` sees the ``tiny`` preset as it ships (its module fixtures do not: they were
    set up before it)."""
    if request.node.get_closest_marker("full_width") is not None:
        monkeypatch.setitem(_config.PRESETS, "tiny", SHIPPED_TINY)


@pytest.hookimpl(hookwrapper=True)
def pytest_fixture_setup(fixturedef, request):
    if fixturedef.scope == "function":  # a session fixture set up inside a module one claims its own folders
        yield
        return
    base = _base(request.config)
    before = set(os.listdir(base))
    try:
        yield
    finally:
        new = {n for n in os.listdir(base) if n not in before and n not in _claimed}  # nested fixtures claim first
        _claimed.update(new)
        if fixturedef.scope in _SCOPES:  # session fixtures' folders stay to the end of the run
            _made.setdefault(id(fixturedef), []).extend(base / n for n in sorted(new))


def pytest_fixture_post_finalizer(fixturedef, request):
    folders = _made.pop(id(fixturedef), None)
    if not folders:
        return
    node = request.node.nodeid
    if any(f == node or f.startswith((node + "::", node + "/")) for f in _failed):
        return  # a failed test used them: kept for debugging, as its own tmp_path is
    for folder in folders:
        _claimed.discard(folder.name)
        shutil.rmtree(folder, ignore_errors=True)


@pytest.hookimpl(hookwrapper=True)
def pytest_runtest_makereport(item, call):
    outcome = yield
    if outcome.get_result().failed:
        _failed.append(item.nodeid)


@pytest.hookimpl(hookwrapper=True)
def pytest_runtest_teardown(item):
    if _DISK_REPORT:
        tmp = getattr(item, "funcargs", {}).get("tmp_path")
        with open(_DISK_REPORT, "a") as out:
            out.write(f"{_bytes_under(tmp) if tmp else 0}\t{_bytes_under(_base(item.config))}\t{item.nodeid}\n")
    yield


def io_counters(path: Path = _IO) -> dict[str, int]:
    """``/proc/<pid>/io`` as ``{name: bytes}`` (``wchar``, ``write_bytes``, ...); empty where there is none."""
    try:
        text = path.read_text()
    except OSError:
        return {}
    return {k.strip(): int(v) for k, v in (line.split(":", 1) for line in text.splitlines() if ":" in line)}


@pytest.hookimpl(hookwrapper=True)
def pytest_runtest_protocol(item, nextitem):
    if not _WRITES_REPORT:
        yield
        return
    before = io_counters()
    yield
    after = io_counters()
    wchar, written = (after.get(k, 0) - before.get(k, 0) for k in ("wchar", "write_bytes"))
    with open(_WRITES_REPORT, "a") as out:
        out.write(f"{wchar}\t{written}\t{item.nodeid}\n")


def read_writes(path: str | Path) -> list[tuple[int, int, str]]:
    """A ``URDN_TEST_WRITES`` file -> [(wchar, write_bytes, test id)]."""
    rows = []
    for line in Path(path).read_text().splitlines():
        wchar, written, node = line.split("\t", 2)
        rows.append((int(wchar), int(written), node))
    return rows


def folder_of(node: str) -> str:
    """A test id's folder: ``tests/train`` for ``tests/train/test_a.py::…``, ``tests`` for ``tests/test_b.py::…``."""
    parts = node.split("::", 1)[0].split("/")
    return "/".join(parts[:2]) if len(parts) > 2 else parts[0]


def summary(rows: list[tuple[int, int, str]], top: int = 15) -> str:
    """The total, per folder (most first) and the ``top`` tests that wrote most, in GB (10⁹ bytes) of ``wchar``
    (``write_bytes`` beside it)."""
    def gb(n: int) -> str:
        return f"{n / 1e9:8.3f}"

    lines = [f"{len(rows)} tests wrote {gb(sum(r[0] for r in rows))} GB (wchar), "
             f"{gb(sum(r[1] for r in rows))} GB to storage (write_bytes)", "", "GB wchar  write_bytes  tests  folder"]
    folders: dict[str, list[int]] = {}
    for wchar, written, node in rows:
        f = folders.setdefault(folder_of(node), [0, 0, 0])
        f[0] += wchar
        f[1] += written
        f[2] += 1
    for name, (wchar, written, n) in sorted(folders.items(), key=lambda kv: -kv[1][0]):
        lines.append(f"{gb(wchar)}  {gb(written)}  {n:5d}  {name}")
    lines += ["", f"top {top}: GB wchar  write_bytes  test"]
    for wchar, written, node in sorted(rows, key=lambda r: -r[0])[:top]:
        lines.append(f"{gb(wchar)}  {gb(written)}  {node}")
    return "\n".join(lines)


if __name__ == "__main__":
    import sys

    print(summary(read_writes(sys.argv[1]), int(sys.argv[2]) if len(sys.argv) > 2 else 15))
