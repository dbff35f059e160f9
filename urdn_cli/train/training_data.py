"""What a training run reads: the datasets of ``cfg.data`` and every calibration they span.

``open_training_data(cfg)`` opens the train split (and val, when its file exists) with the whole
split checked up front, and returns ``TrainData`` with one training-size camera per distinct
calibration (``TrainData.cameras``; an item's ``calib`` indexes it). ``data.calib`` forces one
camera on every sample instead.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

from ..cameras import Camera
from ..errors import UserError

if TYPE_CHECKING:
    import torch

AUTO_SPLIT = ("eigen_zhou", "odom", "eigen")
"""``data.split = "auto"``: the first of these whose ``train_files.txt`` the dataset has (Monodepth2
trains on ``eigen_zhou``, and on ``odom`` for KITTI odometry; ``urdn synth``'s one-date KITTI and
WoodScape trees name theirs ``eigen``), else the last."""


@dataclass
class TrainData:
    """What the loop trains on: ``train`` (and ``val``) datasets with the MonoDataset item layout, the
    ``camera`` at the training size, and the dataset ``root`` (for ground truth files) when on disk.
    ``cameras``: every training calibration at the training size, indexed by an item's ``calib``
    (default: ``[camera]``; one camera means every sample is warped with it)."""

    train: torch.utils.data.Dataset
    camera: Camera
    val: torch.utils.data.Dataset | None = None
    root: Path | None = None
    raw: bool = True
    cameras: list[Camera] | None = None

    def __post_init__(self) -> None:
        if not self.cameras:
            self.cameras = [self.camera]

    @property
    def has_odometry(self) -> bool:
        return bool(getattr(self.train, "has_odometry", True))


def training_split(cfg) -> str:
    """``cfg.data.split``, with ``auto`` resolved (``AUTO_SPLIT``) against the dataset root."""
    from ..data.splits import split_path

    if cfg.data.split != "auto":
        return cfg.data.split
    root = cfg.data.root
    return next((s for s in AUTO_SPLIT if root and split_path(root, s, "train").is_file()), AUTO_SPLIT[-1])


def native_camera(cfg) -> Camera | None:
    """The calibration at its own size: ``data.calib`` when given, else the dataset's own calibration
    file of the first training line (the layout's ``calibration_file``), or None."""
    from ..calib import read_camera
    from ..data.layouts import detect, get_layout

    if cfg.data.calib:
        return read_camera(cfg.data.calib, camera=cfg.data.camera or None, rectified=not cfg.data.raw)
    from ..data.layouts import split_lines

    _, lines = split_lines(cfg.data.root, training_split(cfg), "train")
    layout = get_layout(detect(cfg.data.root))
    fp = layout.frame_paths(Path(cfg.data.root), lines[0], raw=cfg.data.raw)
    return read_camera(layout.calibration_file(fp), camera=fp.camera_id, rectified=not cfg.data.raw)


def open_training_data(cfg):
    """Open the train (and, when its split file exists, val) datasets of ``cfg.data`` (docs/design.md, Dataset layouts).

    Resolves ``data.split = "auto"`` (``training_split``, written back into ``cfg``) and ``data.size =
    "auto"`` from the first calibration's aspect ratio and the preset. The
    training cameras are the dataset's calibrations (or ``data.calib``'s one camera, when given) at the
    training size."""
    from ..data import open_dataset
    from ..lut import training_camera
    from .config import auto_size, parse_size

    root = Path(cfg.data.root) if cfg.data.root else None
    if root is None:
        raise UserError("no dataset: pass --data ROOT (or set [workspace].data in urdn.toml)")
    if not root.is_dir():
        raise UserError("dataset root not found", root)
    cfg.data.split = training_split(cfg)  # the run's config says which split it trained on
    kw = dict(split=cfg.data.split, raw=cfg.data.raw, min_speed=cfg.data.min_speed,
              crop=getattr(cfg.data, "crop", "default"))
    native = native_camera(cfg) if cfg.data.calib else None
    train = open_dataset(root, kind="train", augment=cfg.data.augment, size=(64, 64), **kw)
    if cfg.data.size == "auto":
        # the first calibration (cropped, for WoodScape) decides the aspect ratio
        first = (native.width, native.height) if native is not None else next(iter(train.native.values()), None)
        if first is None:
            raise UserError("data.size = auto needs a calibration; pass --set data.size=WxH", root)
        size = auto_size(cfg.run.preset, *first)
    else:
        size = parse_size(cfg.data.size)
    train = train.at_size(size)
    val = None
    from ..data.layouts import has_split

    if has_split(root, cfg.data.split, "val"):
        val = open_dataset(root, kind="val", augment=False, size=size, **kw)
    if cfg.data.calib:
        camera = training_camera(native, size)
        return TrainData(train, camera, val, root, cfg.data.raw, [camera])
    cameras = train.calibrations
    if not cameras:
        raise UserError("the training split has no usable samples (all static?)", root)
    return TrainData(train, cameras[0], val, root, cfg.data.raw, cameras)
