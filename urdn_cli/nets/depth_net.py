"""The depth network: ResNet encoder + PixelShuffle decoder + sigmoid-to-metres output."""

from __future__ import annotations

import torch
from torch import nn

from .camconv import CameraSlot, camera_channels
from .camera_maps import tile
from .depth_decoder import DepthDecoder
from .encoder import ResnetEncoder
from .output import metres_to_sigmoid, sigmoid_to_metres


class DepthNet(nn.Module):
    """``forward(images)`` with images ``(B, 3, H, W)`` in [0, 1] -> dict:
    ``("sigmoid", s)`` ``(B, 1, H/2^s, W/2^s)`` native-resolution sigmoid, ``("metres", s)``
    ``(B, 1, H, W)`` the scale-s output brought to full resolution, in metres (z-depth when
    ``output == "depth"``, distance along the ray when ``"distance"``). The output biases start at
    ``init_depth`` metres.

    ``camera_input = "rays"``: ``forward(images, camera)`` also takes camera maps
    (``nets/camera_maps.py``), ``camera[s]`` ``(B or 1, C, H/2^s, W/2^s)`` for s = 0..max(scales),
    concatenated to the images at the encoder's input and to each output scale's decoder level;
    without ``camera`` the maps ``bind_camera`` bound are used. The widened weights start at 0 and
    draw nothing from the random generator: a seeded rays network starts as the blind one.

    ``width`` multiplies the encoder's and the decoder's channels (1.0: the paper's network; 0.25: a
    sixteenth of the weights, what tests that do not test the network train)."""

    def __init__(
        self,
        num_layers: int = 18,
        output: str = "depth",
        depth_range: tuple[float, float] = (0.1, 100.0),
        super_resolution: bool = True,
        scales=(0, 1, 2, 3),
        init_depth: float | None = 10.0,
        camera_input: str = "none",
        width: float = 1.0,
    ):
        super().__init__()
        extra = camera_channels(camera_input)
        self.camera_input = camera_input
        self.encoder = ResnetEncoder(num_layers, extra_channels=extra, width=width)
        self.decoder = DepthDecoder(self.encoder.num_ch_enc, scales, super_resolution, camera_channels=extra,
                                    width=width)
        if extra:
            self.camera_slot = CameraSlot()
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

    def bind_camera(self, maps) -> None:
        """Bind one camera's maps ``[(C, H_s, W_s)]`` (scales 0..max(scales)) for calls without ``camera``."""
        if self.camera_input == "none":
            raise ValueError("a camera-blind network (camera_input = none) takes no camera maps")
        self.camera_slot.set(maps, next(self.parameters()).device)

    def forward(self, images: torch.Tensor, camera=None) -> dict:
        H, W = images.shape[-2:]
        if self.camera_input == "none":
            if camera is not None:
                raise ValueError("a camera-blind network (camera_input = none) takes no camera maps")
            dec = self.decoder(self.encoder(images), (H, W))
        else:
            maps = camera if camera is not None else self.camera_slot.get()
            if maps is None:
                raise ValueError("a camera-conditioned network (camera_input = rays) needs camera maps")
            maps = [tile(m, images.shape[0]) for m in maps]
            dec = self.decoder(self.encoder(images, maps[0]), (H, W), maps)
        out: dict = {}
        for s in self.scales:
            out[("sigmoid", s)] = dec[s]
            with torch.autocast(images.device.type, enabled=False):  # metres in float32 under bf16 autocast
                out[("metres", s)] = sigmoid_to_metres(dec[("full", s)].float(), self.output, *self.depth_range)
        return out
