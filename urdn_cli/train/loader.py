"""Parallel, seeded, resumable batches for the training loop (``torch.utils.data.DataLoader``).

- Order: ``DistributedSampler`` semantics (seed, epoch; rank r of w takes every w-th sample of the
  epoch's permutation; ``drop_last``), cut into batches; an epoch can start at any batch (resume).
  With ``weights`` (``data.sampler = camera``, ``train/camera_sampler.py``) the epoch is n weighted
  draws with replacement from the same seeded generator instead of a permutation.
- Randomness: every sample is drawn with its own seed, ``sample_seed(seed, epoch, k, rank)`` for the
  k-th sample of the rank's epoch order: torch, numpy's global RNG and ``random`` are reseeded with it
  just before ``dataset[i]`` (in whichever worker runs it). So a batch does not depend on the prefetch
  depth or where a run was resumed (resumption is bit-exact on CPU), nor on the number of workers
  when there are any: each worker computes with one thread. In-process loading (``workers = 0``)
  computes with the trainer's threads, whose float reductions may round differently.
- Speed: ``workers`` processes (``default_workers()``: one per core but one, at most 8), persistent
  across epochs, ``prefetch`` batches each, ``pin_memory`` when training on CUDA.

``collate`` adds ``mask_full`` (a Python bool: every ego-mask pixel of the batch is usable), decided
on the CPU where the batch is built, so the training step need not read a device tensor to know it.
"""

from __future__ import annotations

import os
import random
from collections.abc import Iterator

import numpy as np
import torch

from ..errors import UserError

#: most worker processes chosen automatically (decoding 3 PNGs per sample saturates a GPU well before)
MAX_AUTO_WORKERS = 8


def default_workers(cores: int | None = None) -> int:
    """Worker processes for ``data.workers = -1``: the usable cores less one for the training process,
    at most ``MAX_AUTO_WORKERS`` (0 on a single core: load in-process)."""
    if cores is None:
        cores = len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else (os.cpu_count() or 1)
    return max(0, min(MAX_AUTO_WORKERS, cores - 1))


def resolve_workers(workers: int, cached: bool = False) -> int:
    """``data.workers`` -> a worker count. -1 is ``default_workers()``, or 0 when the dataset is an
    in-memory cache (``data.cache``: its items are already decoded, and a worker's copy of the cache
    would be rebuilt in every worker)."""
    if workers >= 0:
        return workers
    return 0 if cached else default_workers()


def sample_seed(seed: int, epoch: int, k: int, rank: int = 0) -> int:
    """The seed of the k-th sample of ``rank``'s order in ``epoch`` (a 31-bit integer)."""
    return (seed * 1_000_003 + epoch * 104_729 + k * 7919 + rank * 15_485_863 + 1) % (2**31 - 1)


def seed_all(seed: int) -> None:
    """Reseed torch, numpy's legacy global RNG and ``random`` (what datasets draw augmentations from)."""
    random.seed(seed)
    np.random.seed(seed % (2**32))  # noqa: NPY002 - the legacy global RNG is what datasets use
    torch.manual_seed(seed)


class LoadError:
    """A sample that could not be loaded (a ``UserError`` in a worker), carried to the main process
    as its one-line message: the DataLoader would re-raise it with the worker's traceback inside."""

    def __init__(self, message: str):
        self.message = message


class SeededItems(torch.utils.data.Dataset):
    """``dataset`` indexed by ``(i, seed)``: the global RNGs are reseeded with ``seed`` first."""

    def __init__(self, dataset):
        self.dataset = dataset

    def __len__(self) -> int:
        return len(self.dataset)

    def __getitem__(self, key: tuple[int, int]) -> dict | LoadError:
        i, seed = key
        seed_all(seed)
        try:
            return self.dataset[i]
        except UserError as e:
            return LoadError(str(e))


class EpochBatches(torch.utils.data.Sampler):
    """Batches of ``(index, seed)`` for one epoch at a time: ``set_epoch(epoch, start)`` selects the
    epoch and the first batch; iterating yields batches ``start .. len(self) - 1`` of that epoch."""

    def __init__(self, n: int, batch_size: int, seed: int = 0, rank: int = 0, world_size: int = 1,
                 weights: torch.Tensor | None = None):
        if batch_size < 1:
            raise ValueError(f"batch size must be >= 1, got {batch_size}")
        if weights is not None and len(weights) != n:
            raise ValueError(f"weights must have one value per sample ({n}), got {len(weights)}")
        self.n, self.batch_size, self.seed, self.rank, self.world_size = n, batch_size, seed, rank, world_size
        self.weights = weights  # None: a permutation per epoch; else n weighted draws (train/camera_sampler.py)
        self.epoch, self.start = 0, 0

    @property
    def per_rank(self) -> int:
        """Samples a rank sees per epoch (``DistributedSampler(drop_last=True)``'s num_samples)."""
        return self.n // self.world_size

    def __len__(self) -> int:
        """Batches per epoch (a last partial batch is dropped)."""
        return self.per_rank // self.batch_size

    def set_epoch(self, epoch: int, start: int = 0) -> None:
        self.epoch, self.start = int(epoch), int(start)

    def order(self, epoch: int) -> list[int]:
        """The rank's sample order in ``epoch``: exactly ``DistributedSampler(n, world_size, rank,
        shuffle=True, seed, drop_last=True)`` after ``set_epoch(epoch)``."""
        g = torch.Generator()
        g.manual_seed(self.seed + epoch)
        if self.weights is not None:  # n draws with replacement, as WeightedRandomSampler draws them
            perm = torch.multinomial(self.weights, self.n, replacement=True, generator=g).tolist()
        else:
            perm = torch.randperm(self.n, generator=g).tolist()
        total = self.per_rank * self.world_size
        return perm[:total][self.rank : total : self.world_size]

    def __iter__(self) -> Iterator[list[tuple[int, int]]]:
        order, bs = self.order(self.epoch), self.batch_size
        for b in range(self.start, len(self)):
            yield [(order[k], sample_seed(self.seed, self.epoch, k, self.rank)) for k in range(b * bs, (b + 1) * bs)]


def collate(items: list) -> dict | LoadError:
    """``default_collate`` plus ``mask_full`` (see the module docstring); the first ``LoadError`` of
    the batch instead when a sample failed."""
    for it in items:
        if isinstance(it, LoadError):
            return it
    batch = torch.utils.data.default_collate(items)
    if "mask" in batch and torch.is_tensor(batch["mask"]):
        batch["mask_full"] = bool((batch["mask"] > 0.5).all())
    return batch


def _worker_init(_worker_id: int) -> None:
    """One torch thread per worker: the workers are many and the training process wants the cores'
    math. (OpenCV keeps its threads: ``cv2.setNumThreads`` in a forked worker deadlocks once the
    parent has used OpenCV's thread pool, seen with OpenCV 5.1's pthreads backend.)"""
    torch.set_num_threads(1)


class TrainLoader:
    """The training batches of ``dataset``. ``epoch(e, start)`` -> an iterator over that epoch's
    batches from batch ``start`` (dicts as ``collate`` returns them, pinned when ``pin_memory``)."""

    def __init__(self, dataset, batch_size: int, seed: int = 0, rank: int = 0, world_size: int = 1,
                 workers: int = 0, pin_memory: bool = False, prefetch: int = 2, weights: torch.Tensor | None = None):
        self.sampler = EpochBatches(len(dataset), batch_size, seed, rank, world_size, weights)
        self.workers = int(workers)
        kw = {}
        if self.workers > 0:
            kw = dict(persistent_workers=True, prefetch_factor=max(1, prefetch), worker_init_fn=_worker_init)
        self.loader = torch.utils.data.DataLoader(SeededItems(dataset), batch_sampler=self.sampler,
                                                  num_workers=self.workers, collate_fn=collate,
                                                  pin_memory=pin_memory, **kw)

    def __len__(self) -> int:
        return len(self.sampler)

    def epoch(self, epoch: int, start: int = 0) -> Iterator[dict]:
        """The batches of ``epoch`` from batch ``start``; a sample that failed to load raises its
        ``UserError`` (one line) here, in the main process."""
        self.sampler.set_epoch(epoch, start)
        for batch in self.loader:
            if isinstance(batch, LoadError):
                raise UserError(batch.message)
            yield batch

    def close(self) -> None:
        """Stop the worker processes (they also stop when the loader is garbage-collected)."""
        it = getattr(self.loader, "_iterator", None)
        if it is not None and hasattr(it, "_shutdown_workers"):
            it._shutdown_workers()
        self.loader._iterator = None
