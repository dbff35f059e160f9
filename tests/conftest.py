"""Shared test set-up: headless plotting, modest thread use (tests run two workers on two cores)."""

import os

os.environ.setdefault("MPLBACKEND", "Agg")

import torch  # noqa: E402

torch.set_num_threads(1)

# disk use (issue 28): module fixtures' folders removed when they are torn down; URDN_TEST_DISK=FILE measures
from .disk import (  # noqa: E402, F401 - hooks, registered by name
    pytest_fixture_post_finalizer,
    pytest_fixture_setup,
    pytest_runtest_makereport,
    pytest_runtest_teardown,
)
