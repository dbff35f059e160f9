"""The depth network: ResNet encoder + PixelShuffle decoder + sigmoid-to-metres output."""

from __future__ import annotations

import torch
from torch import nn

from .depth_decoder import DepthDecoder
from .encoder import ResnetEncoder
from .output import metres_to_sigmoid, sigmoid_to_metres


class DepthNet(nn.Module):
    """``forward(images)`` with images ``(B, 3, H, W)`` in [0, 1] -> dict:
    ``("sigmoid", s)`` ``(B, 1, H/2^s, W/2^s)`` native-resolution sigmoid, ``("metres", s)``
    ``(B, 1, H, W)`` the scale-s output brought to full resolution, in metres (z-depth when
    ``output == "depth"``, distance along the ray when ``"distance"``). The output biases start at
    ``init_depth`` metres."""

    def __init__(
        self,
        num_layers: int = 18,
        output: str = "depth",
        depth_range: tuple[float, float] = (0.1, 100.0),
        super_resolution: bool = True,
        scales=(0, 1, 2, 3),
        init_depth: float | None = 10.0,
    ):
        super().__init__()
        self.encoder = ResnetEncoder(num_layers)
        self.decoder = DepthDecoder(self.encoder.num_ch_enc, scales, super_resolution)
        self.output = output
        self.depth_range = (float(depth_range[0]), float(depth_range[1]))
        self.scales = tuple(scales)
        sigmoid_to_metres(torch.zeros(1), output, *self.depth_range)  # validates output and range
        if init_depth is not None:
            # start every output near init_depth (scale-aware poses move metres from step one, so a
            # 0.2 m start would put every warped point behind the camera)
            b = float(torch.logit(metres_to_sigmoid(torch.tensor(init_depth), output, *self.depth_range), 1e-6))
            for conv in self.decoder.dispconv.values():
                torch.nn.init.constant_(conv.bias, b)

    def forward(self, images: torch.Tensor) -> dict:
        H, W = images.shape[-2:]
        dec = self.decoder(self.encoder(images), (H, W))
        out: dict = {}
        for s in self.scales:
            out[("sigmoid", s)] = dec[s]
            with torch.autocast(images.device.type, enabled=False):  # metres in float32 under bf16 autocast
                out[("metres", s)] = sigmoid_to_metres(dec[("full", s)].float(), self.output, *self.depth_range)
        return out
