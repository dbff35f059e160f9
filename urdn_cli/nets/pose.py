"""Pose network: ResNet-18 on a frame pair (6 channels) -> axis-angle rotation and translation.

The decoder is Monodepth2's (1×1 squeeze, two 3×3 convs, 1×1 to 6 values, spatial mean) with its
output multiplied by 0.01, so the first poses are small. ``pose_matrix`` builds T = [R | t] (4×4)
by Rodrigues' formula.
"""

from __future__ import annotations

import torch
from torch import nn

from .camconv import CameraSlot, camera_channels
from .camera_maps import tile
from .encoder import ResnetEncoder


class PoseDecoder(nn.Module):
    """``(B, C, h, w)`` encoder features -> axis-angle ``(B, 3)``, translation ``(B, 3)``. Its 256 channels are
    times ``width`` (``encoder.scaled``)."""

    def __init__(self, cin: int, scale: float = 0.01, width: float = 1.0):
        super().__init__()
        from .encoder import scaled

        ch = scaled(256, width)
        self.scale = scale
        self.squeeze = nn.Conv2d(cin, ch, 1)
        self.conv1 = nn.Conv2d(ch, ch, 3, padding=1)
        self.conv2 = nn.Conv2d(ch, ch, 3, padding=1)
        self.out = nn.Conv2d(ch, 6, 1)
        self.relu = nn.ReLU(inplace=False)

    def forward(self, f: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        x = self.relu(self.squeeze(f))
        x = self.relu(self.conv1(x))
        x = self.relu(self.conv2(x))
        x = self.scale * self.out(x).mean((2, 3))
        return x[:, :3], x[:, 3:]


class PoseNet(nn.Module):
    """``forward(pair)`` with pair ``(B, 6, H, W)`` (earlier frame first) -> (axisangle, translation),
    each ``(B, 3)``: the motion T_{later←earlier} ... as a rigid transform of points, see ``pose_matrix``.

    ``camera_input = "rays"``: ``forward(pair, camera)`` also takes the camera maps of scale 0,
    ``camera[0]`` ``(B or 1, C, H, W)`` (``nets/camera_maps.py``; without ``camera``, those
    ``bind_camera`` bound), concatenated at the encoder's input; their weights start at 0.
    ``width`` multiplies the encoder's and the decoder's channels, as the depth network's."""

    def __init__(self, num_layers: int = 18, camera_input: str = "none", width: float = 1.0):
        super().__init__()
        extra = camera_channels(camera_input)
        self.camera_input = camera_input
        self.encoder = ResnetEncoder(num_layers, num_input_images=2, extra_channels=extra, width=width)
        self.decoder = PoseDecoder(self.encoder.num_ch_enc[-1], width=width)
        if extra:
            self.camera_slot = CameraSlot()

    def bind_camera(self, maps) -> None:
        """Bind one camera's maps ``[(C, H, W), ...]`` (scale 0 first) for calls without ``camera``."""
        if self.camera_input == "none":
            raise ValueError("a camera-blind network (camera_input = none) takes no camera maps")
        self.camera_slot.set(list(maps)[:1], next(self.parameters()).device)

    def forward(self, pair: torch.Tensor, camera=None) -> tuple[torch.Tensor, torch.Tensor]:
        if self.camera_input == "none":
            if camera is not None:
                raise ValueError("a camera-blind network (camera_input = none) takes no camera maps")
            return self.decoder(self.encoder(pair)[-1])
        maps = camera if camera is not None else self.camera_slot.get()
        if maps is None:
            raise ValueError("a camera-conditioned network (camera_input = rays) needs camera maps")
        return self.decoder(self.encoder(pair, tile(maps[0], pair.shape[0]))[-1])


def rotation_from_axisangle(aa: torch.Tensor) -> torch.Tensor:
    """Rodrigues: axis-angle ``(B, 3)`` (angle = norm) -> rotation ``(B, 3, 3)``; smooth at 0."""
    theta2 = (aa * aa).sum(-1, keepdim=True)
    small = theta2 < 1e-8
    theta = torch.sqrt(torch.where(small, torch.ones_like(theta2), theta2))
    # sin(θ)/θ and (1 − cos θ)/θ² with Taylor series near 0
    a = torch.where(small, 1 - theta2 / 6, torch.sin(theta) / theta)
    b = torch.where(small, 0.5 - theta2 / 24, (1 - torch.cos(theta)) / torch.where(small, 1, theta2))
    x, y, z = aa[:, 0], aa[:, 1], aa[:, 2]
    zero = torch.zeros_like(x)
    K = torch.stack([zero, -z, y, z, zero, -x, -y, x, zero], -1).view(-1, 3, 3)
    eye = torch.eye(3, dtype=aa.dtype, device=aa.device).expand_as(K)
    return eye + a.unsqueeze(-1) * K + b.unsqueeze(-1) * (K @ K)


def pose_matrix(axisangle: torch.Tensor, translation: torch.Tensor, invert: bool = False) -> torch.Tensor:
    """``(B, 3), (B, 3)`` -> T ``(B, 4, 4)`` = [R | t] (X' = R·X + t); ``invert`` gives T⁻¹."""
    R = rotation_from_axisangle(axisangle)
    t = translation.unsqueeze(-1)
    if invert:
        R = R.transpose(1, 2)
        t = -R @ t
    B = axisangle.shape[0]
    T = torch.zeros(B, 4, 4, dtype=axisangle.dtype, device=axisangle.device)
    T[:, :3, :3] = R
    T[:, :3, 3:] = t
    T[:, 3, 3] = 1
    return T


def invert_pose(T: torch.Tensor) -> torch.Tensor:
    """Rigid inverse ``(B, 4, 4) -> (B, 4, 4)``."""
    R = T[:, :3, :3].transpose(1, 2)
    out = torch.zeros_like(T)
    out[:, :3, :3] = R
    out[:, :3, 3:] = -R @ T[:, :3, 3:]
    out[:, 3, 3] = 1
    return out
