"""A small but real urdn checkpoint (docs/design.md, Checkpoints): an untrained ResNet-18 depth network (of the
tests' width, tests/disk.py), written through the one ``Checkpoint`` type the trainer's checkpoints are read as."""

from __future__ import annotations

from pathlib import Path

import torch

from tests.disk import TEST_WIDTH
from urdn_cli.nets import DepthNet
from urdn_cli.nets.checkpoint import Checkpoint
from urdn_cli.train.config import build


def make_checkpoint(path: Path, camera, size=(128, 64), output="depth", scale_aware=True, seed=0,
                    width: float | None = TEST_WIDTH) -> Path:
    """A light checkpoint (weights, camera, config, arch) for ``camera`` scaled to ``size``; a run without
    odometry (``scale_aware=False``) is marked ``scale_ambiguous``, as the trainer marks it. ``width``: the
    network's ``model.width``, recorded in ``arch`` (the tests' narrow one by default: 4 MB, not 70 MB); None:
    the full network, with no ``arch.width`` (a file from before the key)."""
    torch.manual_seed(seed)
    net = DepthNet(18, output=output, depth_range=(0.1, 100.0), width=1.0 if width is None else width)
    cam = camera.scaled(*size)
    cfg = build("tiny", sets=[f"data.size={size[0]}x{size[1]}", f'model.output="{output}"',
                              f"model.width={1.0 if width is None else width}"])
    return Checkpoint(config=cfg.to_dict(), camera=cam.to_dict(), size=tuple(size), output=output,
                      depth_range=(0.1, 100.0), arch={"encoder_layers": 18, "super_resolution": True,
                                                      "scales": [0, 1, 2, 3],
                                                      **({} if width is None else {"width": width})},
                      models={"depth": net.state_dict()}, scale_ambiguous=not scale_aware,
                      camera_sha256=cam.geometry_sha256()).save(path)
