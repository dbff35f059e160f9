"""ResNet encoders (18, 34, 50) returning the five feature maps a U-Net decoder needs.

Our own implementation with torchvision's module names, so a torchvision-format ImageNet state dict
(``resnet18-f37072fd.pth`` etc., a local file) loads directly. ``num_input_images`` > 1 widens the
first convolution (the pose network sees a frame pair, 6 channels); pretrained first-layer weights
are then tiled and divided by the number of images (Monodepth2's rule).
"""

from __future__ import annotations

from pathlib import Path

import torch
from torch import nn

from ..errors import UserError

#: ImageNet-style input normalisation used by Monodepth2 on [0, 1] images
MEAN, STD = 0.45, 0.225


class BasicBlock(nn.Module):
    expansion = 1

    def __init__(self, inplanes: int, planes: int, stride: int = 1, downsample: nn.Module | None = None):
        super().__init__()
        self.conv1 = nn.Conv2d(inplanes, planes, 3, stride, 1, bias=False)
        self.bn1 = nn.BatchNorm2d(planes)
        self.relu = nn.ReLU(inplace=True)
        self.conv2 = nn.Conv2d(planes, planes, 3, 1, 1, bias=False)
        self.bn2 = nn.BatchNorm2d(planes)
        self.downsample = downsample

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        idt = x if self.downsample is None else self.downsample(x)
        out = self.relu(self.bn1(self.conv1(x)))
        out = self.bn2(self.conv2(out))
        return self.relu(out + idt)


class Bottleneck(nn.Module):
    expansion = 4

    def __init__(self, inplanes: int, planes: int, stride: int = 1, downsample: nn.Module | None = None):
        super().__init__()
        self.conv1 = nn.Conv2d(inplanes, planes, 1, bias=False)
        self.bn1 = nn.BatchNorm2d(planes)
        self.conv2 = nn.Conv2d(planes, planes, 3, stride, 1, bias=False)  # torchvision v1.5: stride here
        self.bn2 = nn.BatchNorm2d(planes)
        self.conv3 = nn.Conv2d(planes, planes * 4, 1, bias=False)
        self.bn3 = nn.BatchNorm2d(planes * 4)
        self.relu = nn.ReLU(inplace=True)
        self.downsample = downsample

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        idt = x if self.downsample is None else self.downsample(x)
        out = self.relu(self.bn1(self.conv1(x)))
        out = self.relu(self.bn2(self.conv2(out)))
        out = self.bn3(self.conv3(out))
        return self.relu(out + idt)


LAYOUTS: dict[int, tuple[type[nn.Module], tuple[int, int, int, int]]] = {
    18: (BasicBlock, (2, 2, 2, 2)),
    34: (BasicBlock, (3, 4, 6, 3)),
    50: (Bottleneck, (3, 4, 6, 3)),
}


class ResnetEncoder(nn.Module):
    """ResNet trunk. ``forward(x)`` with x ``(B, 3·n, H, W)`` in [0, 1] -> five features
    ``[(B, c0, H/2, W/2), (B, c1, H/4, W/4), (B, c2, H/8, W/8), (B, c3, H/16, W/16), (B, c4, H/32, W/32)]``
    with ``num_ch_enc = (c0..c4)`` = (64, 64, 128, 256, 512) for 18/34 and (64, 256, 512, 1024, 2048) for 50.
    """

    def __init__(self, num_layers: int = 18, num_input_images: int = 1):
        super().__init__()
        if num_layers not in LAYOUTS:
            raise ValueError(f"encoder layers must be one of {sorted(LAYOUTS)}, got {num_layers}")
        block, counts = LAYOUTS[num_layers]
        self.num_layers = num_layers
        self.num_input_images = num_input_images
        self.inplanes = 64
        self.conv1 = nn.Conv2d(3 * num_input_images, 64, 7, 2, 3, bias=False)
        self.bn1 = nn.BatchNorm2d(64)
        self.relu = nn.ReLU(inplace=True)
        self.maxpool = nn.MaxPool2d(3, 2, 1)
        self.layer1 = self._make(block, 64, counts[0], 1)
        self.layer2 = self._make(block, 128, counts[1], 2)
        self.layer3 = self._make(block, 256, counts[2], 2)
        self.layer4 = self._make(block, 512, counts[3], 2)
        e = block.expansion
        self.num_ch_enc = (64, 64 * e, 128 * e, 256 * e, 512 * e)
        for m in self.modules():
            if isinstance(m, nn.Conv2d):
                nn.init.kaiming_normal_(m.weight, mode="fan_out", nonlinearity="relu")
            elif isinstance(m, nn.BatchNorm2d):
                nn.init.ones_(m.weight)
                nn.init.zeros_(m.bias)

    def _make(self, block: type[nn.Module], planes: int, n: int, stride: int) -> nn.Sequential:
        down = None
        if stride != 1 or self.inplanes != planes * block.expansion:
            down = nn.Sequential(
                nn.Conv2d(self.inplanes, planes * block.expansion, 1, stride, bias=False),
                nn.BatchNorm2d(planes * block.expansion),
            )
        layers = [block(self.inplanes, planes, stride, down)]
        self.inplanes = planes * block.expansion
        layers += [block(self.inplanes, planes) for _ in range(1, n)]
        return nn.Sequential(*layers)

    def forward(self, x: torch.Tensor) -> list[torch.Tensor]:
        x = (x - MEAN) / STD
        f0 = self.relu(self.bn1(self.conv1(x)))
        f1 = self.layer1(self.maxpool(f0))
        f2 = self.layer2(f1)
        f3 = self.layer3(f2)
        f4 = self.layer4(f3)
        return [f0, f1, f2, f3, f4]


def load_pretrained(encoder: ResnetEncoder, path: str | Path) -> ResnetEncoder:
    """Load a local torchvision-format ResNet state dict into ``encoder`` (``fc.*`` ignored).

    Raises UserError naming the file when it cannot be read or does not match the architecture.
    """
    path = Path(path)
    try:
        sd = torch.load(path, map_location="cpu", weights_only=True)
    except Exception as e:  # noqa: BLE001 - OSError, EOFError, UnpicklingError, RuntimeError: all "unreadable"
        raise UserError(f"cannot read pretrained weights: {e}".split("\n")[0], path) from None
    if isinstance(sd, dict) and "state_dict" in sd and isinstance(sd["state_dict"], dict):
        sd = sd["state_dict"]
    if not isinstance(sd, dict):
        raise UserError("pretrained weights must be a state dict (name -> tensor)", path)
    sd = {k: v for k, v in sd.items() if not k.startswith("fc.")}
    n = encoder.num_input_images
    if n > 1 and "conv1.weight" in sd:
        sd["conv1.weight"] = torch.cat([sd["conv1.weight"]] * n, 1) / n
    own = encoder.state_dict()
    missing = sorted(set(own) - set(sd))
    unexpected = sorted(set(sd) - set(own))
    if missing or unexpected:
        what = f"missing {missing[0]}" if missing else f"unexpected {unexpected[0]}"
        raise UserError(f"not a ResNet-{encoder.num_layers} state dict ({what})", path)
    for k, v in sd.items():
        if tuple(v.shape) != tuple(own[k].shape):
            raise UserError(
                f"not a ResNet-{encoder.num_layers} state dict ({k} has shape {tuple(v.shape)}, "
                f"expected {tuple(own[k].shape)})",
                path,
            )
    encoder.load_state_dict(sd)
    return encoder
