"""``load_predictor``: a trained depth network from a checkpoint, ready to run on images."""

from __future__ import annotations

from pathlib import Path

import torch

from ..cameras import Camera
from ..errors import UserError
from .depth_net import DepthNet

CHECKPOINT_FORMAT = "urdn-checkpoint/1"


class Predictor:
    """Callable: images ``(B, 3, H, W)`` float32 in [0, 1] at ``.size`` -> metres ``(B, 1, H, W)``
    (z-depth when ``.output == "depth"``, distance along the ray when ``"distance"``).

    ``.camera`` is the Camera at the training size, ``.size`` (W, H), ``.depth_range`` (min, max),
    ``.scale_ambiguous`` True when the run had no odometry (metres are then up to an unknown scale).
    """

    def __init__(self, net: DepthNet, camera: Camera, size: tuple[int, int], output: str, ckpt: dict, device):
        self.net = net.eval()
        self.camera = camera
        self.size = (int(size[0]), int(size[1]))
        self.output = output
        self.depth_range = tuple(net.depth_range)
        self.scale_ambiguous = bool(ckpt.get("scale_ambiguous", False))
        self.step = int(ckpt.get("step", 0))
        self.device = torch.device(device)

    @torch.no_grad()
    def __call__(self, images: torch.Tensor) -> torch.Tensor:
        if images.ndim != 4 or images.shape[1] != 3:
            raise ValueError(f"images must be (B, 3, H, W), got {tuple(images.shape)}")
        W, H = self.size
        if tuple(images.shape[-2:]) != (H, W):
            raise ValueError(f"images must be {W}x{H} (the training size), got {images.shape[-1]}x{images.shape[-2]}")
        x = images.to(self.device, torch.float32)
        return self.net(x)[("metres", 0)].float()


def read_checkpoint(path: str | Path, device="cpu") -> dict:
    """The checkpoint dict; UserError naming the file when it is not a urdn checkpoint."""
    path = Path(path)
    if not path.is_file():
        raise UserError("checkpoint not found", path)
    try:
        ckpt = torch.load(path, map_location=device, weights_only=False)
    except Exception as e:  # noqa: BLE001 - any unpickling failure means a bad file
        raise UserError(
            f"cannot read checkpoint: {str(e).splitlines()[0] if str(e) else type(e).__name__}", path
        ) from None
    if not isinstance(ckpt, dict) or "models" not in ckpt or "depth" not in ckpt.get("models", {}):
        raise UserError("not a urdn checkpoint (no models.depth)", path)
    for k in ("camera", "size", "output", "depth_range"):
        if k not in ckpt:
            raise UserError(f"not a urdn checkpoint (missing {k!r})", path)
    return ckpt


def load_predictor(ckpt_path: str | Path, device="cpu") -> Predictor:
    """Build the depth network of a training checkpoint (interface 4) on ``device``."""
    ckpt = read_checkpoint(ckpt_path, device)
    arch = ckpt.get("arch", {})
    net = DepthNet(
        num_layers=int(arch.get("encoder_layers", 18)),
        output=ckpt["output"],
        depth_range=tuple(ckpt["depth_range"]),
        super_resolution=bool(arch.get("super_resolution", True)),
        scales=tuple(arch.get("scales", (0, 1, 2, 3))),
    )
    try:
        net.load_state_dict(ckpt["models"]["depth"])
    except RuntimeError as e:
        raise UserError(f"depth weights do not match the architecture: {str(e).splitlines()[0]}", ckpt_path) from None
    try:
        camera = Camera.from_dict(ckpt["camera"])
    except ValueError as e:
        raise UserError(f"bad camera in checkpoint: {e}", ckpt_path) from None
    return Predictor(net.to(device), camera, tuple(ckpt["size"]), ckpt["output"], ckpt, device)
