"""Camera maps: per-pixel camera input for camera-conditioned networks (``model.camera_input = rays``).

Computed from a ray table (``urdn_cli.lut``), one map stack per scale, from the table's own rays of
that scale (never by resizing another scale). Channels (``CHANNELS``), each 0 at invalid pixels:

- ``ray_x``, ``ray_y``, ``ray_z``: the pixel's unit ray in the camera frame (x right, y down, z
  forward), unitless, each in [-1, 1];
- ``theta``: the incidence angle θ = arccos(ray_z) divided by π, in [0, 1] (0.5 at 90°);
- ``valid``: 1 where the table has a ray, else 0.

This is the CamConvs idea (Fácil et al., CVPR 2019: coordinate and field-of-view maps beside the
features) with the lens model's own unprojection in place of a pinhole's: every lens family gives
the same quantities, so one network can see every camera.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np
import torch

#: the channels of a camera map stack, in order
CHANNELS = ("ray_x", "ray_y", "ray_z", "theta", "valid")
NUM_CHANNELS = len(CHANNELS)


def maps_from_rays(rays, valid) -> torch.Tensor:
    """Unit rays ``(..., H, W, 3)`` and valid mask ``(..., H, W)`` -> camera maps ``(..., C, H, W)``
    float32 with C = ``NUM_CHANNELS`` (module docstring), every channel 0 where not valid."""
    r = torch.as_tensor(np.asarray(rays) if isinstance(rays, np.ndarray) else rays).to(torch.float64)
    ok = torch.as_tensor(np.asarray(valid) if isinstance(valid, np.ndarray) else valid).to(torch.bool)
    if r.shape[-1] != 3 or r.shape[:-1] != ok.shape:
        raise ValueError(f"rays must be (..., H, W, 3) and valid (..., H, W), got {tuple(r.shape)} and "
                         f"{tuple(ok.shape)}")
    theta = torch.arccos(r[..., 2].clamp(-1.0, 1.0)) / math.pi
    out = torch.cat([r, theta.unsqueeze(-1), torch.ones_like(theta).unsqueeze(-1)], -1)
    out = torch.where(ok.unsqueeze(-1), out, torch.zeros_like(out)).to(torch.float32)
    return out.movedim(-1, -3).contiguous()


def table_maps(lut, scales: Sequence[int] | int) -> list[torch.Tensor]:
    """The camera maps of a ray table (``urdn_cli.lut.Lut``) at each of ``scales`` (a list of scale
    indices, or a count n for 0..n−1): ``[(C, H_s, W_s)]``, each from scale s's own rays and mask.
    IndexError when the table lacks a scale."""
    wanted = range(scales) if isinstance(scales, int) else scales
    return [maps_from_rays(lut.rays(s), lut.valid(s)) for s in wanted]


def batch_maps(per_camera: Sequence[Sequence[torch.Tensor]], index) -> list[torch.Tensor]:
    """Per-sample maps of a batch: ``per_camera[k][s]`` ``(C, H_s, W_s)`` is camera k's map at scale
    s, ``index`` ``(B,)`` each sample's camera -> ``[(B, C, H_s, W_s)]`` per scale."""
    idx = torch.as_tensor(index, dtype=torch.long)
    out = []
    for s in range(len(per_camera[0])):
        stack = torch.stack([m[s] for m in per_camera])
        out.append(stack.index_select(0, idx.to(stack.device)))  # no host read: the index may live on the GPU
    return out


def tile(maps: torch.Tensor, batch: int) -> torch.Tensor:
    """Maps ``(b, C, h, w)`` (or one camera's ``(C, h, w)``) for a network batch of ``batch`` samples:
    expanded when b = 1, repeated ``batch / b`` times along the batch (the objective stacks frames
    frame-major, ``(k·B, ...)``, and the pose pairs pair-major) when b divides it. ValueError otherwise."""
    if maps.dim() == 3:
        maps = maps.unsqueeze(0)
    b = maps.shape[0]
    if b == 1:  # first, even for a batch of one: a traced graph (export) then keeps its batch free
        return maps.expand(batch, -1, -1, -1)
    if b == batch:
        return maps
    if batch % b:
        raise ValueError(f"camera maps for {b} samples cannot serve a batch of {batch}")
    return maps.repeat(batch // b, 1, 1, 1)


def camera_table_maps(camera, size: Sequence[int], scales: int) -> list[torch.Tensor]:
    """``table_maps`` of ``camera``'s ray table at ``size`` (W, H) with ``scales`` scales, baked in
    memory by ``urdn_cli.lut.bake`` (training's solver and float32 rays; nothing written). UserError
    when the bake would not fit in the memory available (``limits.check_memory``)."""
    from ..limits import bake_memory, check_memory
    from ..lut import bake

    check_memory(bake_memory(size), f"baking the {size[0]}x{size[1]} ray table of the camera maps")
    return table_maps(bake(camera, size, scales), scales)


def stored_table_maps(camera, size: Sequence[int], scales: int, folder, device, table=None):
    """``table_maps`` of ``camera``'s stored ray table, batched and on ``device``, and the table's path.

    The table is ``urdn_cli.lut.get_or_bake``'s at ``size`` (W, H) with ``scales`` scales in ``folder``
    (or the file ``table``): the one content key training and serving share. Returns
    ``([(1, C, H_s, W_s)], path or None)``. OSError when the table cannot be written.
    """
    from ..lut import get_or_bake

    lut = get_or_bake(camera, size, scales=scales, folder=folder, table=table)
    return [m.unsqueeze(0).to(device) for m in table_maps(lut, scales)], lut.path
