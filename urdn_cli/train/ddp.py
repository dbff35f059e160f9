"""DistributedDataParallel plumbing for ``torchrun --nproc_per_node N -m urdn_cli train …``.

torchrun sets RANK, WORLD_SIZE, LOCAL_RANK (and the rendezvous address); without them training
runs in one process. Backend: NCCL when the device is CUDA, gloo on CPU. Only rank 0 logs,
validates and writes checkpoints; a step is skipped on every rank when any rank had nothing to learn.
"""

from __future__ import annotations

import os
from dataclasses import dataclass

import torch
import torch.distributed as dist


@dataclass
class Dist:
    rank: int = 0
    world_size: int = 1
    local_rank: int = 0
    #: ``setup`` created the process group (so ``cleanup`` destroys it; a caller's own group is left alone)
    owns_group: bool = False

    @property
    def enabled(self) -> bool:
        return self.world_size > 1

    @property
    def is_main(self) -> bool:
        return self.rank == 0


def setup(device_kind: str) -> Dist:
    """Initialise the process group from torchrun's environment (no-op for a single process)."""
    world = int(os.environ.get("WORLD_SIZE", "1"))
    if world <= 1:
        return Dist()
    rank, local = int(os.environ["RANK"]), int(os.environ.get("LOCAL_RANK", "0"))
    owns = not dist.is_initialized()
    if owns:
        backend = "nccl" if device_kind == "cuda" else "gloo"
        if backend == "nccl":
            torch.cuda.set_device(local)
        dist.init_process_group(backend=backend)
    return Dist(rank, world, local, owns)


def wrap(model: torch.nn.Module, d: Dist, device: torch.device) -> torch.nn.Module:
    """DistributedDataParallel around ``model`` when running distributed, else ``model``."""
    if not d.enabled:
        return model
    ids = [device.index] if device.type == "cuda" else None
    return torch.nn.parallel.DistributedDataParallel(model, device_ids=ids)


def any_flag(flag: bool, d: Dist, device: torch.device) -> bool:
    """True when ``flag`` is True on any rank."""
    if not d.enabled:
        return flag
    t = torch.tensor([1.0 if flag else 0.0], device=device)
    dist.all_reduce(t, op=dist.ReduceOp.MAX)
    return bool(t.item() > 0)


def barrier(d: Dist) -> None:
    if d.enabled:
        dist.barrier()


def cleanup(d: Dist) -> None:
    """Destroy the process group that ``setup`` created (after the last collective of a run)."""
    if d.enabled and d.owns_group and dist.is_initialized():
        dist.destroy_process_group()


def unwrap(model: torch.nn.Module) -> torch.nn.Module:
    return getattr(model, "module", model)
