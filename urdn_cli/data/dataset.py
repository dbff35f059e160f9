"""``MonoDataset``: frames t−1, t, t+1 with odometry displacements, for self-supervised training.

Item ``i`` (a dict):
- ``color`` float32 (3, 3, H, W) in [0, 1]: frames t−1, t, t+1 resized to the training size
  (``cv2.INTER_AREA`` when shrinking, linear otherwise; the pixel-centre rule of ``Camera.scaled``);
- ``color_aug``: the same frames colour-augmented as Monodepth2 does (``data/augment.py``: with
  p = 0.5 one ColorJitter draw, brightness, contrast, saturation ±0.2, hue ±0.1 in random order, for
  all three frames) when ``augment``, else equal to ``color``; no flips (a
  flipped off-centre principal point would be another camera);
- ``displacement`` float32 (2,): metres travelled t−1→t and t→t+1 (NaN without odometry);
- ``mask`` float32 (1, H, W): 1 = usable (car-body masks when present, else all ones);
- ``index`` int, ``line`` str (the split line);
- ``calib`` int: the sample's calibration, an index into ``.calibrations`` (the training-size cameras);
- ``pair`` bool: True when there is no frame t+1 (a WoodScape (previous, current) pair; frame t+1
  is then a copy of frame t and its displacement 0, and the objective leaves it out).

Every file a sample needs is checked when the dataset opens, for the whole split; the first
problem is reported in one UserError naming the file (with the count of the others). A line whose
frame t−1 or t+1 is not in its drive (or has no timestamp) is left out and listed in ``.skipped``
(split line, reason), so that a split like Monodepth2's ``eigen_full`` opens. Training splits
leave out static frames (mean speed under ``min_speed`` m/s). A dataset spanning several calibrations
keeps one camera per calibration in ``.cameras`` (key -> camera, first-seen order; ``.camera`` is the
first); a drive without odometry gives NaN displacements and ``has_odometry`` False. WoodScape frames
are cropped to their car-body box (``crops``) before resizing, and their camera is the cropped one.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
import torch

from ..cameras import Camera
from ..errors import UserError
from .augment import monodepth2_jitter
from .split_files import SplitLine


@dataclass
class Sample:
    line: SplitLine
    images: tuple[Path, Path, Path]
    displacement: np.ndarray
    mask: Path | None
    camera_key: str
    crop: tuple[int, int, int, int] | None = None  # (x0, y0, width, height) in the image's own pixels
    pair: bool = False
    image_size: tuple[int, int] | None = None  # the whole image's (W, H) when cropped


def _missing(paths) -> list[str]:
    return sorted({str(p) for p in paths if not Path(p).is_file() or Path(p).stat().st_size == 0})


def _raise_missing(missing: list[tuple[str, str, str]]) -> None:
    """``missing`` [(path, what, split line)]: one UserError naming the first file and counting the rest."""
    if missing:
        path, what, line = missing[0]
        more = len({m[0] for m in missing}) - 1
        raise UserError(f"{what} not found or empty (split line {line!r})"
                        + (f"; {more} more file(s) of the split are missing too" if more else ""), path)


def image_file(path: Path) -> Path:
    """``path`` (a ``.png``) or, when only that exists, its ``.jpg`` copy (Monodepth2's suggested
    conversion of KITTI to JPEG)."""
    if not path.is_file():
        jpg = path.with_suffix(".jpg")
        if jpg.is_file():
            return jpg
    return path


def load_image(path: Path, size: tuple[int, int], expect: tuple[int, int] | None = None,
               crop: tuple[int, int, int, int] | None = None) -> np.ndarray:
    """PNG/JPEG -> float32 (3, H, W) RGB in [0, 1] at ``size`` = (W, H). UserError if unreadable, or if
    its size is not ``expect`` (the calibration's: the camera is scaled from there, so they must agree).
    ``crop`` (x0, y0, width, height): the window kept before resizing."""
    import cv2

    from ..images import decode, probe

    data, (w0, h0), _ = probe(path)  # the header's size, bounded and checked before decoding
    if expect is not None and (w0, h0) != tuple(expect):
        raise UserError(f"image is {w0}x{h0} but its calibration is {expect[0]}x{expect[1]}", path)
    img = decode(data, cv2.IMREAD_COLOR, path)
    if expect is not None and (img.shape[1], img.shape[0]) != tuple(expect):
        raise UserError(f"image is {img.shape[1]}x{img.shape[0]} but its calibration is {expect[0]}x{expect[1]}",
                        path)
    if crop is not None:
        x0, y0, w, h = crop
        img = img[y0:y0 + h, x0:x0 + w]
    W, H = size
    if (img.shape[1], img.shape[0]) != (W, H):
        shrink = img.shape[1] > W or img.shape[0] > H
        img = cv2.resize(img, (W, H), interpolation=cv2.INTER_AREA if shrink else cv2.INTER_LINEAR)
    return np.ascontiguousarray(img[..., ::-1].transpose(2, 0, 1), dtype=np.float32) / 255.0


class MonoDataset(torch.utils.data.Dataset):
    """See the module docstring. Built by ``open_dataset`` (``cameras``: at their calibration size)."""

    def __init__(self, root: Path, samples: list[Sample], cameras: dict[str, Camera], size: tuple[int, int],
                 augment: bool, has_odometry: bool, layout: str, raw: bool) -> None:
        self.root, self.samples, self.size = root, samples, size
        self.native = {k: (c.width, c.height) for k, c in cameras.items()}  # calibration sizes
        self.native_cameras = dict(cameras)
        self.cameras = {k: c.scaled(*size) for k, c in cameras.items()}
        cameras = self.cameras
        self.camera = next(iter(cameras.values())) if cameras else None
        self.calib_index = {k: i for i, k in enumerate(cameras)}
        self.augment, self.has_odometry, self.layout, self.raw = augment, has_odometry, layout, raw
        self.skipped: list[tuple[str, str]] = []  # (split line, why): lines without frames t−1/t+1

    def at_size(self, size: tuple[int, int]) -> MonoDataset:
        """The same samples at another training size (W, H)."""
        ds = MonoDataset(self.root, self.samples, self.native_cameras, (int(size[0]), int(size[1])), self.augment,
                         self.has_odometry, self.layout, self.raw)
        ds.skipped = self.skipped
        return ds

    @property
    def calibrations(self) -> list[Camera]:
        """The training-size camera of every calibration, indexed by an item's ``calib``."""
        return list(self.cameras.values())

    def __len__(self) -> int:
        return len(self.samples)

    def __getitem__(self, i: int) -> dict:
        if not 0 <= i < len(self.samples):
            raise IndexError(i)
        s = self.samples[i]
        native = self.native[s.camera_key]
        if s.crop is not None:  # the calibration is the cropped window's; the file is the whole image
            native = s.image_size
        color = torch.from_numpy(np.stack([load_image(p, self.size, native, s.crop) for p in s.images]))
        aug = monodepth2_jitter(color) if self.augment else color.clone()
        W, H = self.size
        if s.mask is not None:
            import cv2

            from ..images import read_image

            m = read_image(s.mask, cv2.IMREAD_GRAYSCALE, "mask image")
            if s.crop is not None:
                x0, y0, w, h = s.crop
                m = m[y0:y0 + h, x0:x0 + w]
            m = cv2.resize(m, (W, H), interpolation=cv2.INTER_NEAREST)
            mask = torch.from_numpy((m > 0).astype(np.float32))[None]
        else:
            mask = torch.ones((1, H, W), dtype=torch.float32)
        return {"color": color, "color_aug": aug, "displacement": torch.from_numpy(s.displacement.copy()),
                "mask": mask, "index": i, "line": str(s.line), "calib": self.calib_index[s.camera_key],
                "pair": s.pair}


def distinct_names(cams: dict[str, Camera]) -> dict[str, Camera]:
    """Cameras whose name another calibration of the split shares get the calibration's key in their
    name (``kitti_02`` -> ``kitti_02_2011_09_28``; WoodScape ``FV`` -> ``FV_<sha8>``), so that a table
    named after one (``luts/<name>_<W>x<H>.h5``) is never taken for another's."""
    from collections import Counter
    from dataclasses import replace

    count = Counter(c.name for c in cams.values())
    out = {}
    for key, c in cams.items():
        if count[c.name] > 1:
            date_or_cam, rest = key.split("/", 1)
            tag = date_or_cam if date_or_cam[:1].isdigit() else rest[:8]  # a KITTI date, or the sha
            c = replace(c, name=f"{c.name}_{tag}", _cache={})
        out[key] = c
    return out


def open_dataset(root: str | Path, split: str = "eigen", kind: str = "train", size: tuple[int, int] = (608, 224),
                 raw: bool = True, augment: bool = False, min_speed: float = 0.5,
                 crop: str = "default") -> MonoDataset:
    """Open split ``<root>/splits/<split>/<kind>_files.txt`` at training ``size`` (W, H).

    ``raw``: distorted images and the raw camera (KITTI ``_extract``; WoodScape is always raw), else the
    rectified ``_sync`` images and pinhole. ``MonoDataset.camera`` is that camera scaled to ``size``.
    ``crop``: WoodScape car-body crops (``crops.parse_crops``: "default", "none" or boxes).
    """
    from .crops import parse_crops
    from .layouts import get_layout

    root = Path(root)
    from .layouts import detect

    layout = detect(root)
    from .layouts import split_lines

    _, lines = split_lines(root, split, kind, layout)  # the split file (a frames folder: its default split)
    train = kind == "train"
    lay = get_layout(layout)
    found = lay.samples(root, lines, raw, train, min_speed, parse_crops(crop))
    samples, cams, odometry = found[:3]
    from .paths import inside

    for s in samples:  # every layout's images stay inside the dataset (a symlink out is never read)
        for p in s.images:
            inside(root, p, f"image of split line {str(s.line)!r}")
    W, H = int(size[0]), int(size[1])
    cams = distinct_names(cams)
    ds = MonoDataset(root, samples, cams, (W, H), augment, odometry, layout, raw or lay.always_raw)
    ds.skipped = list(found[3]) if len(found) > 3 else []
    return ds
