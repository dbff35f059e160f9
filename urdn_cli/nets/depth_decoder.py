"""Depth decoder: U-Net with sub-pixel convolution (PixelShuffle) upsampling, ICNR-initialised.

No batch norm. Sigmoid outputs at 4 scales; each is also brought to the full input resolution
(bilinear), so every scale's loss is computed at full resolution (Monodepth2's v2 scheme).
``super_resolution=False`` (the ablation) upsamples with nearest-neighbour interpolation instead.
"""

from __future__ import annotations

import torch
import torch.nn.functional as F
from torch import nn


def icnr_(weight: torch.Tensor, scale: int = 2, init=nn.init.kaiming_normal_) -> torch.Tensor:
    """ICNR (Aitken et al. 2017): initialise a conv weight ``(C·s², C_in, k, k)`` feeding
    PixelShuffle(s) so that, at start, sub-pixel convolution equals nearest-neighbour upsampling of a
    conv with ``C`` outputs (every group of s² output channels shares one kernel): no checkerboard."""
    out_ch, in_ch, kh, kw = weight.shape
    if out_ch % (scale * scale):
        raise ValueError(f"output channels {out_ch} not divisible by scale² = {scale * scale}")
    sub = torch.empty(out_ch // (scale * scale), in_ch, kh, kw)
    init(sub)
    # PixelShuffle maps channel c·s² + i to sub-pixel i of output channel c
    full = sub.repeat_interleave(scale * scale, dim=0)
    with torch.no_grad():
        weight.copy_(full)
    return weight


class ConvBlock(nn.Module):
    """3×3 conv (replicate padding: works down to 1-pixel feature maps) + ELU. ``(B, Cin, H, W) -> (B, Cout, H, W)``."""

    def __init__(self, cin: int, cout: int):
        super().__init__()
        self.conv = nn.Conv2d(cin, cout, 3, padding=1, padding_mode="replicate")
        self.act = nn.ELU(inplace=True)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return self.act(self.conv(x))


class SubPixelUp(nn.Module):
    """×2 super-resolution: conv to 4·C channels (ICNR), PixelShuffle(2), ELU.
    ``(B, C, H, W) -> (B, C, 2H, 2W)``."""

    def __init__(self, ch: int):
        super().__init__()
        self.conv = nn.Conv2d(ch, ch * 4, 3, padding=1, padding_mode="replicate")
        icnr_(self.conv.weight, 2)
        nn.init.zeros_(self.conv.bias)
        self.shuffle = nn.PixelShuffle(2)
        self.act = nn.ELU(inplace=True)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return self.act(self.shuffle(self.conv(x)))


class NearestUp(nn.Module):
    """Plain ×2 nearest-neighbour upsampling (the ablation). ``(B, C, H, W) -> (B, C, 2H, 2W)``."""

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return F.interpolate(x, scale_factor=2, mode="nearest")


class DepthDecoder(nn.Module):
    """``forward(features, size)`` -> ``{s: (B, 1, H/2^s, W/2^s) sigmoid}`` for s in ``scales``,
    plus ``{("full", s): (B, 1, H, W)}`` each brought to the full resolution ``size = (H, W)``.

    ``camera_channels`` > 0 (CamConvs): ``forward(features, size, camera)`` also takes camera maps,
    ``camera[s]`` ``(B, camera_channels, H/2^s, W/2^s)`` for every output scale s, concatenated to the
    input of that level's second convolution (after the skip connection); their weights start at 0.
    ``width`` multiplies the decoder's channels ``(16, 32, 64, 128, 256)`` (``encoder.scaled``; 0.25: 4 … 64)."""

    def __init__(self, num_ch_enc: tuple[int, ...], scales=(0, 1, 2, 3), super_resolution: bool = True,
                 camera_channels: int = 0, width: float = 1.0):
        super().__init__()
        from .encoder import scaled

        self.scales = tuple(scales)
        self.num_ch_enc = tuple(num_ch_enc)
        self.num_ch_dec = tuple(scaled(c, width) for c in (16, 32, 64, 128, 256))
        self.super_resolution = super_resolution
        self.upconv0 = nn.ModuleList()
        self.up = nn.ModuleList()
        self.upconv1 = nn.ModuleList()
        for i in range(4, -1, -1):
            cin = self.num_ch_enc[-1] if i == 4 else self.num_ch_dec[i + 1]
            cout = self.num_ch_dec[i]
            self.upconv0.append(ConvBlock(cin, cout))
            self.up.append(SubPixelUp(cout) if super_resolution else NearestUp())
            c1 = cout + (self.num_ch_enc[i - 1] if i > 0 else 0)
            self.upconv1.append(ConvBlock(c1, cout))
        self.dispconv = nn.ModuleDict(
            {str(s): nn.Conv2d(self.num_ch_dec[s], 1, 3, padding=1, padding_mode="replicate") for s in self.scales}
        )
        self.camera_channels = int(camera_channels)
        if self.camera_channels:  # after every random initialisation: the blind network's weights, plus zeros
            from .camconv import widen_input_

            for s in self.scales:
                widen_input_(self.upconv1[4 - s].conv, self.camera_channels)

    def forward(self, features: list[torch.Tensor], size: tuple[int, int], camera=None) -> dict:
        out: dict = {}
        x = features[-1]
        for j, i in enumerate(range(4, -1, -1)):
            x = self.up[j](self.upconv0[j](x))
            if i > 0:
                skip = features[i - 1]
                if x.shape[-2:] != skip.shape[-2:]:
                    x = F.interpolate(x, size=skip.shape[-2:], mode="nearest")
                x = torch.cat([x, skip], 1)
            if camera is not None and i in self.scales:
                m = camera[i]
                if m.shape[-2:] != x.shape[-2:]:
                    raise ValueError(f"camera maps of scale {i} are {m.shape[-1]}x{m.shape[-2]}, the decoder's "
                                     f"features {x.shape[-1]}x{x.shape[-2]}")
                x = torch.cat([x, m.to(x.dtype)], 1)
            x = self.upconv1[j](x)
            if i in self.scales:
                s = torch.sigmoid(self.dispconv[str(i)](x))
                out[i] = s
                out[("full", i)] = (
                    s
                    if s.shape[-2:] == tuple(size)
                    else F.interpolate(s, size=size, mode="bilinear", align_corners=False)
                )
        return out
