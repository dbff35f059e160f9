"""Shared test set-up: headless plotting, modest thread use (tests run two workers on two cores)."""

import os

os.environ.setdefault("MPLBACKEND", "Agg")

import torch  # noqa: E402

torch.set_num_threads(1)

# Opt-in disk report: URDN_TEST_DISK=FILE appends, for each test, its tmp_path's size and its worker's whole
# base temporary folder (module-scoped fixtures included) just before teardown removes a passed test's folder
# (tmp_path_retention_policy = "failed" in pyproject.toml: pytest removes a passed test's tmp_path at teardown
# and, when every test passed, the whole base folder at the end). Columns: bytes_tmp_path, bytes_basetemp, nodeid.
_DISK_REPORT = os.environ.get("URDN_TEST_DISK")


def _bytes_under(path) -> int:
    total = 0
    for root, _dirs, files in os.walk(path):
        for name in files:
            try:
                total += os.lstat(os.path.join(root, name)).st_size
            except OSError:
                pass
    return total


if _DISK_REPORT:
    import pytest  # noqa: E402

    @pytest.hookimpl(hookwrapper=True)
    def pytest_runtest_teardown(item):
        tmp = getattr(item, "funcargs", {}).get("tmp_path")
        base = item.config._tmp_path_factory.getbasetemp()
        with open(_DISK_REPORT, "a") as out:
            out.write(f"{_bytes_under(tmp) if tmp else 0}\t{_bytes_under(base)}\t{item.nodeid}\n")
        yield
