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
    (default: ``[camera]``; one camera means every sample is warped with it). ``sampler``: what
    ``data.sampler = auto`` means for this data (``camera`` for a lens zoo of several calibrations,
    train/camera_sampler.py)."""

    train: torch.utils.data.Dataset
    camera: Camera
    val: torch.utils.data.Dataset | None = None
    root: Path | None = None
    raw: bool = True
    cameras: list[Camera] | None = None
    sampler: str = "uniform"

    def __post_init__(self) -> None:
        if not self.cameras:
            self.cameras = [self.camera]

    @property
    def has_odometry(self) -> bool:
        return bool(getattr(self.train, "has_odometry", True))


def training_split(cfg, root: str | Path | None = None) -> str:
    """``cfg.data.split``, with ``auto`` resolved (``AUTO_SPLIT``) against the dataset root (``root``:
    another dataset's, a zoo's first lens)."""
    from ..data.splits import split_path

    if cfg.data.split != "auto":
        return cfg.data.split
    root = root or cfg.data.root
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

    root = Path(cfg.data.root) if cfg.data.root else None
    if root is None:
        raise UserError("no dataset: pass --data ROOT (or set [workspace].data in urdn.toml)")
    if not root.is_dir():
        raise UserError("dataset root not found", root)
    from ..data.zoo import is_zoo

    if is_zoo(root):
        return _open_zoo(cfg, root)
    if cfg.data.lenses:
        raise UserError(f"data.lenses = {cfg.data.lenses!r} needs a lens zoo (a folder with lenses.json, "
                        "urdn synth --lens-zoo N)", root)
    cfg.data.split = training_split(cfg)  # the run's config says which split it trained on
    kw = dict(split=cfg.data.split, raw=cfg.data.raw, min_speed=cfg.data.min_speed,
              crop=getattr(cfg.data, "crop", "default"))
    native = native_camera(cfg) if cfg.data.calib else None
    train = open_dataset(root, kind="train", augment=cfg.data.augment, size=(64, 64), **kw)
    size = _training_size(cfg, (native.width, native.height) if native is not None else
                          next(iter(train.native.values()), None), root)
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


def _training_size(cfg, first: tuple[int, int] | None, root: Path) -> tuple[int, int]:
    """``data.size``: WxH, or for ``auto`` the preset's size for the first calibration's (W, H) (cropped,
    for WoodScape): one training size for every camera of the run, each scaled to it."""
    from .config import auto_size, parse_size

    if cfg.data.size != "auto":
        return parse_size(cfg.data.size)
    if first is None:
        raise UserError("data.size = auto needs a calibration; pass --set data.size=WxH", root)
    return auto_size(cfg.run.preset, *first)


def _open_zoo(cfg, zoo: Path) -> TrainData:
    """A lens zoo's chosen lenses (``data.lenses``, ``data/zoo.py``): each lens dataset's train (and val)
    split, as one ``CameraConcat`` of them at one training size; ``data.split = auto`` is resolved
    against the first chosen lens. ``root`` is None: each item names its own lens's folder."""
    from ..data import open_dataset
    from ..data.camera_concat import CameraConcat
    from ..data.layouts import has_split
    from ..data.zoo import read_zoo, select_lenses

    if cfg.data.calib:
        raise UserError("data.calib forces one camera on every sample; a lens zoo trains each lens with its own "
                        "calibration (leave --calib out)", zoo)
    lenses = select_lenses(read_zoo(zoo), cfg.data.lenses)
    cfg.data.split = training_split(cfg, lenses[0].root)
    kw = dict(split=cfg.data.split, raw=cfg.data.raw, min_speed=cfg.data.min_speed,
              crop=getattr(cfg.data, "crop", "default"))
    train = CameraConcat([(x.name, open_dataset(x.root, kind="train", augment=cfg.data.augment, size=(64, 64),
                                                **kw)) for x in lenses])
    size = _training_size(cfg, next(iter(train.native.values()), None), zoo)
    train = train.at_size(size)
    with_val = [x for x in lenses if has_split(x.root, cfg.data.split, "val")]
    val = CameraConcat([(x.name, open_dataset(x.root, kind="val", augment=False, size=size, **kw))
                        for x in with_val]) if with_val else None
    cameras = train.calibrations
    if not cameras or not len(train):
        raise UserError("the training splits of the chosen lenses have no usable samples (all static?)", zoo)
    # data.sampler = auto: camera-balanced draws when the chosen lenses are several calibrations
    return TrainData(train, cameras[0], val, None, cfg.data.raw, cameras,
                     sampler="camera" if len(cameras) > 1 else "uniform")
