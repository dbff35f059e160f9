"""The torch device a command runs on: checked once, before any file is read or written."""

from __future__ import annotations

from typing import TYPE_CHECKING

from .errors import UserError

if TYPE_CHECKING:
    import torch


def check_device(name: str, what: str = "--device") -> torch.device:
    """``name`` as a torch device. UserError when it is not a device name or names CUDA on a machine without it."""
    import torch

    try:
        device = torch.device(name)
    except (RuntimeError, TypeError, ValueError):
        raise UserError(f"{what} {name!r}: not a device (cpu, cuda, cuda:1, ...)") from None
    if device.type == "cuda" and not torch.cuda.is_available():
        raise UserError(f"{what} {name}: CUDA is not available on this machine")
    if device.type == "cuda" and device.index is not None and device.index >= torch.cuda.device_count():
        raise UserError(f"{what} {name}: this machine has {torch.cuda.device_count()} CUDA device(s)")
    return device
