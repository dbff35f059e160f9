"""Shared test set-up: headless plotting, modest thread use (tests run two workers on two cores), and the run's
disk use (tests/disk.py: narrow networks in the trainings, folders removed as the run goes, measurements)."""

import os

os.environ.setdefault("MPLBACKEND", "Agg")

import torch  # noqa: E402

torch.set_num_threads(1)

# disk use (issue 28): the tiny preset's networks narrowed (model.width = disk.TEST_WIDTH, but for tests marked
# full_width), module fixtures' folders removed when they are torn down; URDN_TEST_DISK=FILE and
# URDN_TEST_WRITES=FILE measure
from .disk import (  # noqa: E402, F401 - hooks and a fixture, registered by name
    pytest_configure,
    pytest_fixture_post_finalizer,
    pytest_fixture_setup,
    pytest_runtest_makereport,
    pytest_runtest_protocol,
    pytest_runtest_teardown,
    pytest_unconfigure,
    shipped_tiny_when_full_width,
)
