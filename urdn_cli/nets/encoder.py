"""ResNet encoders (18, 34, 50) returning the five feature maps a U-Net decoder needs.

Our own implementation with torchvision's module names, so a torchvision-format ImageNet state dict
(``resnet18-f37072fd.pth`` etc.: a local file, or ``"imagenet"`` for the torch hub cache) or timm's
``.safetensors`` loads directly; the missing ``num_batches_tracked`` buffers of torchvision's files
are filled in. ``num_input_images`` > 1 widens the first convolution (the pose network sees a frame
pair, 6 channels); pretrained first-layer weights are then tiled and divided by the number of
images (Monodepth2's rule). ``width`` multiplies every stage's channels (``scaled``; 0.25: 16/32/64/128 for a
ResNet-18, what the tests train); 1.0 is the paper's network, the only one ImageNet weights fit.
"""

from __future__ import annotations

from pathlib import Path

import torch
from torch import nn

from ..errors import UserError
from .imagenet import IMAGENET_FILES, IMAGENET_URL, fetch
from .weights_check import load_problem, non_finite

#: ImageNet-style input normalisation used by Monodepth2 on [0, 1] images
MEAN, STD = 0.45, 0.225


def scaled(channels: int, width: float) -> int:
    """``channels`` × ``width``, rounded, at least 1 (``width`` = 1 gives ``channels`` itself)."""
    return max(1, int(round(channels * width)))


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
    ``extra_channels`` > 0: ``forward(x, extra)`` also takes camera maps ``(B, extra_channels, H, W)``
    (``nets/camera_maps.py``), concatenated after the images' normalisation; their first-conv weights start at 0.
    ``width``: every channel count above times ``width`` (``scaled``), e.g. 0.25 -> (16, 16, 32, 64, 128).
    """

    def __init__(self, num_layers: int = 18, num_input_images: int = 1, extra_channels: int = 0,
                 width: float = 1.0):
        super().__init__()
        if num_layers not in LAYOUTS:
            raise ValueError(f"encoder layers must be one of {sorted(LAYOUTS)}, got {num_layers}")
        block, counts = LAYOUTS[num_layers]
        self.num_layers = num_layers
        self.num_input_images = num_input_images
        self.width = float(width)
        stem, p1, p2, p3, p4 = (scaled(c, self.width) for c in (64, 64, 128, 256, 512))
        self.inplanes = stem
        self.conv1 = nn.Conv2d(3 * num_input_images, stem, 7, 2, 3, bias=False)
        self.bn1 = nn.BatchNorm2d(stem)
        self.relu = nn.ReLU(inplace=True)
        self.maxpool = nn.MaxPool2d(3, 2, 1)
        self.layer1 = self._make(block, p1, counts[0], 1)
        self.layer2 = self._make(block, p2, counts[1], 2)
        self.layer3 = self._make(block, p3, counts[2], 2)
        self.layer4 = self._make(block, p4, counts[3], 2)
        e = block.expansion
        self.num_ch_enc = (stem, p1 * e, p2 * e, p3 * e, p4 * e)
        for m in self.modules():
            if isinstance(m, nn.Conv2d):
                nn.init.kaiming_normal_(m.weight, mode="fan_out", nonlinearity="relu")
            elif isinstance(m, nn.BatchNorm2d):
                nn.init.ones_(m.weight)
                nn.init.zeros_(m.bias)
        # camera maps (nets/camconv.py): extra first-conv inputs after the images, their weights zero
        self.extra_channels = int(extra_channels)
        if self.extra_channels:
            from .camconv import widen_input_

            widen_input_(self.conv1, self.extra_channels)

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

    def forward(self, x: torch.Tensor, extra: torch.Tensor | None = None) -> list[torch.Tensor]:
        x = (x - MEAN) / STD
        if extra is not None:  # camera maps ``(B, extra_channels, H, W)``, not normalised
            x = torch.cat([x, extra.to(x.dtype)], 1)
        f0 = self.relu(self.bn1(self.conv1(x)))
        f1 = self.layer1(self.maxpool(f0))
        f2 = self.layer2(f1)
        f3 = self.layer3(f2)
        f4 = self.layer4(f3)
        return [f0, f1, f2, f3, f4]


def imagenet_path(num_layers: int, hub_dir: str | Path | None = None) -> Path:
    """The torchvision ImageNet file for ResNet-``num_layers`` in the torch hub cache
    (``hub_dir`` or ``torch.hub.get_dir()``, then ``checkpoints/``). UserError saying what to download
    and where to put it when none is there."""
    folder = Path(hub_dir if hub_dir is not None else torch.hub.get_dir()) / "checkpoints"
    names = IMAGENET_FILES[num_layers]
    for name in names:
        if (folder / name).is_file():
            return folder / name
    raise UserError(
        f"ImageNet weights for ResNet-{num_layers} not found: download {IMAGENET_URL}{names[0]} "
        f"to {folder / names[0]} (or set model.pretrained to a file, or to \"\" to train from scratch)"
    )


def read_state_dict(path: str | Path) -> dict[str, torch.Tensor]:
    """A weights file -> ``{name: tensor}``: torch ``.pth``/``.pt`` (read with ``weights_only``; a
    ``state_dict`` or ``model`` entry is unwrapped) or ``.safetensors`` (timm's format; needs the
    ``safetensors`` package). UserError naming the file when it is missing, corrupt or truncated."""
    path = Path(path)
    if not path.exists():
        raise UserError("pretrained weights not found", path)
    from ..inputs import regular_file

    regular_file(path, "pretrained weights file")  # a FIFO or a device: one line, never opened
    if path.suffix == ".safetensors":
        try:
            from safetensors.torch import load_file
        except ImportError:
            raise UserError("reading .safetensors needs the safetensors package (pip install safetensors)",
                            path) from None
        try:
            sd = load_file(str(path), device="cpu")
        except Exception as e:  # noqa: BLE001 - SafetensorError, OSError: all "unreadable"
            raise UserError(f"cannot read pretrained weights: {_first_line(e)}", path) from None
    else:
        import zipfile

        from ..inputs import MAX_CHECKPOINT_BYTES, check_zip, regular_file

        regular_file(path, "pretrained weights file", MAX_CHECKPOINT_BYTES)
        if zipfile.is_zipfile(path):  # members bounded before torch inflates them (old .pth files are not zips)
            check_zip(path, "pretrained weights file", MAX_CHECKPOINT_BYTES, max_ratio=64)
        import warnings

        try:
            with warnings.catch_warnings():  # torch warns about odd pickle protocols in garbage: one line is ours
                warnings.simplefilter("ignore")
                sd = torch.load(path, map_location="cpu", weights_only=True)
        except Exception as e:  # noqa: BLE001 - OSError, EOFError, UnpicklingError, RuntimeError: all "unreadable"
            why = load_problem(e)  # a refused object is named; torch's unsafe-retry advice is not
            why = why if why.startswith("refused") else f"cannot read pretrained weights: {why}"
            raise UserError(why, path) from None
    for key in ("state_dict", "model"):
        if isinstance(sd, dict) and isinstance(sd.get(key), dict):
            sd = sd[key]
    if not isinstance(sd, dict) or not all(isinstance(k, str) and torch.is_tensor(v) for k, v in sd.items()):
        raise UserError("pretrained weights must be a state dict (name -> tensor)", path)
    key = non_finite(sd)
    if key is not None:
        raise UserError(f"refused: the pretrained weights hold NaN or infinity ({key})", path)
    return sd


def _first_line(e: Exception) -> str:
    text = str(e).strip()
    return text.splitlines()[0] if text else type(e).__name__


def resnet_depth(sd: dict[str, torch.Tensor]) -> int | None:
    """Which ResNet (18, 34, 50) a torchvision-named state dict is, from its block counts and block
    type; None when it is none of them."""
    counts = []
    for i in range(1, 5):
        blocks = {k.split(".")[1] for k in sd if k.startswith(f"layer{i}.")}
        counts.append(len(blocks))
    bottleneck = any(k.endswith("conv3.weight") for k in sd)
    for n, (block, layout) in LAYOUTS.items():
        if tuple(counts) == layout and (block is Bottleneck) == bottleneck:
            return n
    return None


def adapt_state_dict(sd: dict[str, torch.Tensor], encoder: ResnetEncoder, path: str | Path) -> dict:
    """A torchvision-format ResNet state dict made to fit ``encoder``: ``fc.*`` dropped, missing
    ``num_batches_tracked`` buffers (torchvision's own files lack them) filled with the encoder's,
    and for an encoder of n > 1 input images the first convolution repeated over the n frames and
    divided by n (Monodepth2's rule: ``(64, 3, 7, 7) -> (64, 3n, 7, 7)``). UserError naming ``path``
    when it is another architecture."""
    sd = {k: v for k, v in sd.items() if not k.startswith("fc.")}
    own = encoder.state_dict()
    arch = resnet_depth(sd)
    if arch is not None and arch != encoder.num_layers:
        raise UserError(f"these are ResNet-{arch} weights, but the encoder is a ResNet-{encoder.num_layers}", path)
    for k, v in own.items():
        if k.endswith("num_batches_tracked") and k not in sd:
            sd[k] = v.clone()
    n = encoder.num_input_images
    if n > 1 and "conv1.weight" in sd and sd["conv1.weight"].dim() == 4 and sd["conv1.weight"].shape[1] == 3:
        sd["conv1.weight"] = torch.cat([sd["conv1.weight"]] * n, 1) / n
    extra = getattr(encoder, "extra_channels", 0)
    w = sd.get("conv1.weight")
    if extra and torch.is_tensor(w) and w.dim() == 4 and w.shape[1] == 3 * n:  # camera-map inputs start at zero
        sd["conv1.weight"] = torch.cat([w, w.new_zeros(w.shape[0], extra, *w.shape[2:])], 1)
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
        if not v.is_floating_point() and own[k].is_floating_point():
            raise UserError(f"not a ResNet state dict ({k} is {v.dtype})", path)
    return sd


def load_pretrained(encoder: ResnetEncoder, source: str | Path, hub_dir: str | Path | None = None) -> ResnetEncoder:
    """Load torchvision-format ResNet weights into ``encoder`` (in place; returned).

    ``source``: ``"imagenet"`` (torchvision's file for the encoder's depth in the torch hub cache,
    see ``imagenet_path``) or a path to a ``.pth``/``.pt``/``.safetensors`` file. Raises UserError
    naming the file when it cannot be read or is another architecture."""
    path = imagenet_path(encoder.num_layers, hub_dir) if str(source) == "imagenet" else Path(source)
    sd = adapt_state_dict(read_state_dict(path), encoder, path)
    own = encoder.state_dict()
    encoder.load_state_dict({k: v.to(own[k].dtype) for k, v in sd.items()})
    return encoder


def pretrained_sources(pretrained: str, pose_pretrained: str, encoder_layers: int) -> tuple[str, str]:
    """(depth encoder source, pose encoder source) from ``model.pretrained`` and
    ``model.pose_pretrained`` ("" = from scratch). The pose encoder is a ResNet-18; its ``"auto"``
    follows ``model.pretrained``: ImageNet when that is ImageNet, the same file when the depth
    encoder is a ResNet-18 too, else from scratch (a ResNet-34/50 file does not fit it)."""
    if pose_pretrained != "auto":
        return pretrained, pose_pretrained
    if pretrained in ("", "imagenet") or encoder_layers == 18:
        return pretrained, pretrained
    return pretrained, ""


def pretrained_files(pretrained: str, pose_pretrained: str, encoder_layers: int,
                     hub_dir: str | Path | None = None) -> tuple[Path | None, Path | None]:
    """The weights files the depth and pose encoders start from (None: from scratch), with
    ``"imagenet"`` resolved in the torch hub cache, downloaded there when absent (``nets/imagenet.py``);
    UserError (one line: what to download and where) when a file is not there and cannot be had. Run
    it before any other work."""
    out = []
    for source, layers in zip(pretrained_sources(pretrained, pose_pretrained, encoder_layers),
                              (encoder_layers, 18), strict=True):
        if not source:
            out.append(None)
            continue
        if source == "imagenet":  # the hub cache's file, downloaded (hash checked) when absent
            path = fetch(layers, hub_dir)
        else:
            path = Path(source)
        if not path.is_file():
            raise UserError("pretrained weights not found", path)
        out.append(path)
    return out[0], out[1]


def check_pretrained(pretrained: str, pose_pretrained: str, encoder_layers: int,
                     hub_dir: str | Path | None = None) -> None:
    """``pretrained_files`` plus a read of each file against its encoder's architecture, so a bad
    file (another ResNet, corrupt, truncated) is a one-line UserError before any other work."""
    depth_w, pose_w = pretrained_files(pretrained, pose_pretrained, encoder_layers, hub_dir)
    for path, layers, n in ((depth_w, encoder_layers, 1), (pose_w, 18, 2)):
        if path is not None:
            adapt_state_dict(read_state_dict(path), ResnetEncoder(layers, n), path)
