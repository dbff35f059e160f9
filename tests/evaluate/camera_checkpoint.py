"""Small but real checkpoints for serving on unseen cameras: a camera-conditioned one (``camera_input =
rays``) whose camera channels carry weight (as a trained one's do: at initialisation they are zero and
the maps would change nothing), and a camera-blind one; both list their training calibrations, as the
trainer writes them."""

from __future__ import annotations

from pathlib import Path

import torch

from tests.disk import TEST_WIDTH
from urdn_cli.nets import DepthNet
from urdn_cli.nets.camera_maps import NUM_CHANNELS
from urdn_cli.nets.checkpoint import Checkpoint
from urdn_cli.train.config import build


def make_camera_checkpoint(path: Path, camera, size=(64, 32), camera_input: str = "rays", output: str = "distance",
                           cameras=None, seed: int = 0) -> Path:
    """A light checkpoint for ``camera`` scaled to ``size`` (W, H), with ``cameras`` (default
    ``[camera]``) as its training calibrations. A rays network gets N(0, 0.5²) weights on the camera
    channels of its first convolution and of every decoder level that takes maps."""
    torch.manual_seed(seed)
    net = DepthNet(18, output=output, depth_range=(0.1, 100.0), camera_input=camera_input, width=TEST_WIDTH)
    if camera_input == "rays":
        g = torch.Generator().manual_seed(seed + 1)
        with torch.no_grad():
            w = net.encoder.conv1.weight
            w[:, 3:] = torch.randn(w[:, 3:].shape, generator=g) * 0.5
            for name, p in net.decoder.named_parameters():
                if name.startswith("upconv1.") and name.endswith("conv.weight"):
                    p[:, -NUM_CHANNELS:] = torch.randn(p[:, -NUM_CHANNELS:].shape, generator=g) * 0.05
    cam = camera.scaled(*size)
    cfg = build("tiny", sets=[f"data.size={size[0]}x{size[1]}", f'model.output="{output}"',
                              f'model.camera_input="{camera_input}"'])
    listed = [camera] if cameras is None else list(cameras)
    return Checkpoint(config=cfg.to_dict(), camera=cam.to_dict(), size=tuple(size), output=output,
                      depth_range=(0.1, 100.0), arch={"encoder_layers": 18, "super_resolution": True,
                                                      "scales": [0, 1, 2, 3], "camera_input": camera_input,
                                                      "width": TEST_WIDTH},  # narrow: tests/disk.py
                      models={"depth": net.state_dict()}, camera_sha256=cam.geometry_sha256(),
                      extra={"cameras": [c.scaled(*size).to_dict() for c in listed]}).save(path)
