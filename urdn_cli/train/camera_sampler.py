"""The camera-balanced sampler (``data.sampler``): every training calibration equally likely per draw.

``uniform`` (the default for every run but a lens zoo's): each epoch is a seeded permutation of the
samples (``loader.EpochBatches``, ``DistributedSampler``'s order). ``camera``: each epoch is
``len(dataset)`` draws with replacement, sample i with weight ``1 / (K · n_k)`` where ``k`` is its
calibration, ``n_k`` that calibration's sample count and ``K`` the number of calibrations with
samples, so each calibration is drawn with probability 1/K whatever its share of the split (a small
camera set is not drowned by a large one). The draws are ``torch.multinomial`` (what
``torch.utils.data.WeightedRandomSampler`` draws with) on a generator seeded with ``run.seed +
epoch``: every rank draws the same epoch and takes every w-th draw, as the uniform order does, so DDP,
resumption and the per-sample seeds work unchanged. ``auto``: ``camera`` for a lens zoo
of several lenses (``TrainData.sampler``), else ``uniform``.
"""

from __future__ import annotations

from collections import Counter

import torch

from ..errors import UserError

SAMPLERS = ("auto", "uniform", "camera")


def sample_calibrations(dataset) -> list[int] | None:
    """Every sample's ``calib`` ``(n,)`` without reading an image (a ``MonoDataset``, a ``CameraConcat``,
    either inside a ``CachedDataset``), or None for a dataset that does not say."""
    ds = getattr(dataset, "base", dataset)
    if hasattr(ds, "sample_calibrations"):
        return list(ds.sample_calibrations())
    if hasattr(ds, "samples") and hasattr(ds, "calib_index"):
        return [ds.calib_index[s.camera_key] for s in ds.samples]
    return None


def camera_weights(calibs: list[int]) -> torch.Tensor:
    """``(n,)`` float64 draw probabilities: ``1 / (K · n_k)`` for a sample of calibration k (module docstring)."""
    count = Counter(calibs)
    k = len(count)
    return torch.tensor([1.0 / (k * count[c]) for c in calibs], dtype=torch.float64)


def resolve_sampler(name: str, auto: str) -> str:
    """``data.sampler`` -> ``uniform`` | ``camera`` (``auto``: what the data says, ``TrainData.sampler``)."""
    if name not in SAMPLERS:
        raise UserError(f"data.sampler must be one of {', '.join(SAMPLERS)}, got {name!r}")
    return auto if name == "auto" else name


def draw_weights(name: str, auto: str, dataset) -> torch.Tensor | None:
    """The per-sample weights of the resolved sampler (None: the uniform permutation)."""
    if resolve_sampler(name, auto) == "uniform":
        return None
    calibs = sample_calibrations(dataset)
    if calibs is None:
        raise UserError("data.sampler = camera needs a dataset whose samples name their calibration "
                        "(set data.sampler = uniform)")
    return camera_weights(calibs)
