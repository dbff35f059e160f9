"""Test-run disk use (issue 28), a pytest plugin that tests/conftest.py takes in.

Function level: pyproject.toml's ``tmp_path_retention_policy = "failed"`` makes pytest itself remove a passed
test's ``tmp_path`` at its teardown, keep a failed test's, and remove the whole base folder at the end of a run
where every test passed (tests/test_tmp_cleanup.py shows all three).

Module level (this plugin): the folders a module-, class- or package-scoped fixture makes with
``tmp_path_factory.mktemp`` are removed when that fixture is torn down (its module finished) unless a test under
it failed, so a run's peak is the tests running at once plus the module fixtures in use, not every module's
fixtures until the run ends (test_checkpoint.py's alone were 1.8 GB).

Measurement: ``URDN_TEST_DISK=FILE`` appends, for each test, just before its teardown, the bytes under its
``tmp_path`` and under its worker's whole base folder, and the test's id (tab-separated).
"""

from __future__ import annotations

import os
import shutil
from pathlib import Path

import pytest

_DISK_REPORT = os.environ.get("URDN_TEST_DISK")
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
