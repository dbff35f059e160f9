"""Camera input to a network (CamConvs, Fácil et al., CVPR 2019): camera maps concatenated to a
convolution's input, and maps bound to a network for one camera.

``widen_input_`` gives a convolution extra input channels whose weights start at zero, so a widened
network computes at initialisation what the camera-blind one computes (and draws nothing from the
random generator: a seeded camera-conditioned network starts with the blind one's weights).
``CameraSlot`` holds the maps of one camera on a network (non-persistent buffers: never in the
state dict, moved by ``.to``), for callers that run the network on images alone (validation,
``urdn predict``, export).
"""

from __future__ import annotations

from collections.abc import Sequence

import torch
from torch import nn

from .camera_maps import NUM_CHANNELS

#: ``model.camera_input``: "none" (the camera-blind network) or "rays" (camera maps, ``camera_maps``)
CAMERA_INPUTS = ("none", "rays")


def camera_channels(camera_input: str) -> int:
    """Extra input channels ``camera_input`` adds (0 for "none"); ValueError for an unknown value."""
    if camera_input not in CAMERA_INPUTS:
        raise ValueError(f"camera_input must be one of {', '.join(CAMERA_INPUTS)}, got {camera_input!r}")
    return 0 if camera_input == "none" else NUM_CHANNELS


@torch.no_grad()
def widen_input_(conv: nn.Conv2d, extra: int) -> nn.Conv2d:
    """Append ``extra`` input channels to ``conv`` (in place; returned), their weights zero:
    ``(O, I, k, k) -> (O, I + extra, k, k)``, so ``conv(cat([x, m]))`` equals the old ``conv(x)``."""
    if extra <= 0:
        return conv
    if conv.groups != 1:
        raise ValueError("only an ungrouped convolution can be widened")
    w = conv.weight
    conv.weight = nn.Parameter(torch.cat([w.detach(), w.new_zeros(w.shape[0], extra, *w.shape[2:])], 1),
                               requires_grad=w.requires_grad)
    conv.in_channels += extra
    return conv


class CameraSlot(nn.Module):
    """The camera maps bound to a network: ``set(maps)`` with ``[(C, H_s, W_s)]`` (or ``(1, C, ...)``)
    per scale; ``get()`` -> ``[(1, C, H_s, W_s)]`` or None when nothing is bound."""

    def __init__(self):
        super().__init__()
        self.count = 0

    def set(self, maps: Sequence[torch.Tensor], device=None) -> None:
        for i, m in enumerate(maps):
            m = m.unsqueeze(0) if m.dim() == 3 else m
            if m.dim() != 4 or m.shape[0] != 1:
                raise ValueError(f"bound camera maps must be (C, H, W) or (1, C, H, W), got {tuple(m.shape)}")
            self.register_buffer(f"s{i}", m.to(device=device, dtype=torch.float32), persistent=False)
        for i in range(len(maps), self.count):
            delattr(self, f"s{i}")
        self.count = len(maps)

    def get(self) -> list[torch.Tensor] | None:
        return [getattr(self, f"s{i}") for i in range(self.count)] if self.count else None
