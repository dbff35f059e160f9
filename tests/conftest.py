"""Shared test set-up: headless plotting, modest thread use (tests run two workers on two cores)."""

import os

os.environ.setdefault("MPLBACKEND", "Agg")

import torch  # noqa: E402

torch.set_num_threads(1)
