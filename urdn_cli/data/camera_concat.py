"""Several datasets (one per camera: a lens zoo's) as one training dataset with the ``MonoDataset`` API.

``CameraConcat([(name, MonoDataset), ...])`` takes the items of every part, interleaved: item ``i``
is item ``k`` of part ``p`` for the ``i``-th pair of the order p = 0, 1, …, P−1 for k = 0, then for
k = 1, … (a part that has run out is passed over), so that the first N items (what validation
scores) hold every part equally while any is left. An item is its part's item with ``calib``
offset by the calibrations of the parts before it (an index into ``.calibrations``), ``index`` = i,
and ``root`` (str): its part's dataset folder, where its ground truth files are.

Each part's cameras are renamed after it (``name``, or ``name_<camera name>`` for a part of several
calibrations), so that no two lenses share a name (a table named after one is never taken for
another's), and ``native`` / ``cameras`` are keyed ``<name>:<calibration key>``. Every part is at
the one training size (``at_size``): cameras of different native sizes are all scaled to it.
"""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import torch

from ..cameras import Camera
from .dataset import MonoDataset


def _renamed(name: str, ds: MonoDataset) -> MonoDataset:
    """``ds`` with its calibrations named after ``name`` (the module docstring)."""
    one = len(ds.native_cameras) == 1
    cams = {k: replace(c, name=name if one else f"{name}_{c.name}", _cache={}) for k, c in ds.native_cameras.items()}
    out = MonoDataset(ds.root, ds.samples, cams, ds.size, ds.augment, ds.has_odometry, ds.layout, ds.raw)
    out.skipped = list(ds.skipped)
    return out


class CameraConcat(torch.utils.data.Dataset):
    """See the module docstring. ``parts``: (name, dataset) pairs, names distinct."""

    def __init__(self, parts: list[tuple[str, MonoDataset]], _renamed_already: bool = False):
        if not parts:
            raise ValueError("CameraConcat needs at least one dataset")
        self.names = [n for n, _ in parts]
        self.parts = [d if _renamed_already else _renamed(n, d) for n, d in parts]
        self.offsets, total = [], 0
        for d in self.parts:
            self.offsets.append(total)
            total += len(d.calibrations)
        longest = max(len(d) for d in self.parts)
        self.order = [(p, k) for k in range(longest) for p, d in enumerate(self.parts) if k < len(d)]
        first = self.parts[0]
        self.size, self.augment, self.raw = first.size, first.augment, all(d.raw for d in self.parts)
        self.has_odometry = all(d.has_odometry for d in self.parts)
        layouts = {d.layout for d in self.parts}
        self.layout = first.layout if len(layouts) == 1 else "mixed"
        self.root = None  # items carry their own root
        named = list(zip(self.names, self.parts, strict=True))
        self.native = {f"{n}:{k}": v for n, d in named for k, v in d.native.items()}
        self.cameras = {f"{n}:{k}": c for n, d in named for k, c in d.cameras.items()}
        self.camera = next(iter(self.cameras.values()), None)
        self.samples = [self.parts[p].samples[k] for p, k in self.order]
        self.skipped = [(f"{n}:{line}", why) for n, d in named for line, why in d.skipped]

    def at_size(self, size: tuple[int, int]) -> CameraConcat:
        """The same parts at another training size (W, H)."""
        return CameraConcat([(n, d.at_size(size)) for n, d in zip(self.names, self.parts, strict=True)],
                            _renamed_already=True)

    @property
    def calibrations(self) -> list[Camera]:
        """The training-size camera of every part's every calibration, indexed by an item's ``calib``."""
        return [c for d in self.parts for c in d.calibrations]

    def sample_calibrations(self) -> list[int]:
        """Item ``i``'s ``calib`` for every i, without reading an image."""
        return [self.offsets[p] + self.parts[p].calib_index[self.parts[p].samples[k].camera_key]
                for p, k in self.order]

    def part_of(self, i: int) -> str:
        """The name of the part item ``i`` comes from."""
        return self.names[self.order[i][0]]

    def __len__(self) -> int:
        return len(self.order)

    def __getitem__(self, i: int) -> dict:
        if not 0 <= i < len(self.order):
            raise IndexError(i)
        p, k = self.order[i]
        item = self.parts[p][k]
        item["calib"] = self.offsets[p] + int(item["calib"])
        item["index"] = i
        item["root"] = str(Path(self.parts[p].root))
        return item
