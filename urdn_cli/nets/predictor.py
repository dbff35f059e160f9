"""``load_predictor``: a trained depth network from a checkpoint, ready to run on images."""

from __future__ import annotations

from pathlib import Path

import torch

from ..cameras import Camera
from .checkpoint import FORMAT, SCHEMA_VERSION, Checkpoint, load_checkpoint
from .depth_net import DepthNet

CHECKPOINT_FORMAT = FORMAT  # kept for callers of the schema-1 name
__all__ = ["CHECKPOINT_FORMAT", "SCHEMA_VERSION", "Predictor", "load_predictor", "read_checkpoint"]


class Predictor:
    """Callable: images ``(B, 3, H, W)`` float32 in [0, 1] at ``.size`` -> metres ``(B, 1, H, W)``
    (z-depth when ``.output == "depth"``, distance along the ray when ``"distance"``). A camera-conditioned
    one (``.camera_input == "rays"``) also takes ``camera``: the images' camera maps ``[(B or 1, C, h, w)]``
    per scale (``nets/deploy.ServedCameras``); without them it runs on its own camera's.

    ``.camera`` is the Camera at the training size, ``.size`` (W, H), ``.depth_range`` (min, max),
    ``.scale_ambiguous`` True when the run had no odometry (metres are then up to an unknown scale),
    ``.checkpoint`` the ``Checkpoint`` it was built from.
    """

    def __init__(self, net: DepthNet, camera: Camera, size: tuple[int, int], output: str,
                 ckpt: Checkpoint | dict, device):
        self.net = net.eval()
        self.camera = camera
        self.size = (int(size[0]), int(size[1]))
        self.output = output
        self.depth_range = tuple(net.depth_range)
        get = (lambda k, dflt: getattr(ckpt, k, dflt)) if isinstance(ckpt, Checkpoint) else ckpt.get
        self.scale_ambiguous = bool(get("scale_ambiguous", False))
        self.step = int(get("step", 0))
        self.checkpoint = ckpt
        self.device = torch.device(device)
        self.camera_input = getattr(net, "camera_input", "none")

    @torch.no_grad()
    def __call__(self, images: torch.Tensor, camera=None) -> torch.Tensor:
        if images.ndim != 4 or images.shape[1] != 3:
            raise ValueError(f"images must be (B, 3, H, W), got {tuple(images.shape)}")
        W, H = self.size
        if tuple(images.shape[-2:]) != (H, W):
            raise ValueError(f"images must be {W}x{H} (the training size), got {images.shape[-1]}x{images.shape[-2]}")
        x = images.to(self.device, torch.float32)
        if camera is None:
            return self.net(x)[("metres", 0)].float()
        return self.net(x, [m.to(self.device) for m in camera])[("metres", 0)].float()


def read_checkpoint(path: str | Path, device="cpu") -> dict:
    """The checkpoint as a plain dict (schema: ``nets.checkpoint``); UserError naming the file when
    it is not a safe, valid urdn checkpoint. Prefer ``load_checkpoint`` for new code."""
    return load_checkpoint(path, device).to_dict()


def load_predictor(ckpt_path: str | Path, device="cpu") -> Predictor:
    """Build the depth network of a checkpoint (``last.pt``, ``model.pt`` or ``epoch_NNN.pt``) on ``device``."""
    from ..limits import check_memory, net_memory

    ckpt = load_checkpoint(ckpt_path, "cpu")
    W, H = ckpt.size  # the size the checkpoint declares: one image at it must fit before anything is built
    check_memory(net_memory((W, H), 1), f"{ckpt_path}: running the network at {W}x{H} (the checkpoint's size)")
    camera = ckpt.camera_obj()
    net = ckpt.depth_net(device)
    return Predictor(net, camera, ckpt.size, ckpt.output, ckpt, device)
