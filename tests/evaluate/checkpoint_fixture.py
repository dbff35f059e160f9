"""A small but real urdn checkpoint (docs/design.md, Checkpoints): an untrained ResNet-18 depth network."""

from __future__ import annotations

from pathlib import Path

import torch

from urdn_cli.nets import DepthNet


def make_checkpoint(path: Path, camera, size=(128, 64), output="depth", scale_aware=True, seed=0) -> Path:
    torch.manual_seed(seed)
    net = DepthNet(18, output=output, depth_range=(0.1, 100.0))
    torch.save({
        "format": "urdn-checkpoint/1",
        "config": {"scale_aware": scale_aware, "size": f"{size[0]}x{size[1]}"},
        "camera": camera.scaled(*size).to_dict(),
        "size": list(size),
        "output": output,
        "depth_range": [0.1, 100.0],
        "scale_ambiguous": not scale_aware,
        "arch": {"encoder_layers": 18, "super_resolution": True, "scales": [0, 1, 2, 3]},
        "models": {"depth": net.state_dict()},
    }, path)
    return path
