"""The table bank: one ray table per distinct training calibration, as warp geometry per scale.

A run trains on the calibrations of its split in first-seen order (``TrainData.cameras``, each at
the training size); item ``calib`` of a dataset sample is its index there. Each distinct calibration
is loaded from (or baked into) the workspace's ``luts/`` once, through ``urdn_cli.lut.get_or_bake``,
and held as ``WarpGeometry`` per scale; ``for_batch(calib)`` gives a batch's geometry (its own
``WarpGeometry`` when the batch is of one calibration, else a ``BatchGeometry``).
"""

from __future__ import annotations

import hashlib
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path

import torch

from ..cameras import Camera
from ..errors import UserError
from .view_synthesis import BatchGeometry, WarpGeometry


@dataclass
class TableBank:
    """``geoms[k][s]``: calibration k's geometry at scale s (scale 0 at the training size)."""

    cameras: list[Camera]
    geoms: list[list[WarpGeometry]]
    paths: list[Path] = field(default_factory=list)

    @classmethod
    def build(cls, cameras: Sequence[Camera], size: tuple[int, int], scales: int, folder: str | Path,
              device, table: str | Path | None = None) -> TableBank:
        """Load or bake the table of every calibration (``cameras`` at their training size) at ``size``
        with ``scales`` scales into ``folder``; identical geometries share one table. ``table``: the one
        file to train on (``data.lut``; a split of one calibration only). ``paths``: the file of each
        distinct table, in first-seen order."""
        from ..lut import get_or_bake

        distinct = len({c.geometry_sha256() for c in cameras})
        if table is not None and distinct > 1:
            raise UserError(f"data.lut names one table, but the split has {distinct} calibrations "
                            "(leave data.lut empty: each gets its own)", table)
        by_sha: dict[str, list[WarpGeometry]] = {}
        geoms, paths = [], []
        for cam in cameras:
            sha = cam.geometry_sha256()
            if sha not in by_sha:
                try:
                    lut = get_or_bake(cam, size, scales=scales, folder=Path(folder), table=table)
                except OSError as e:
                    raise UserError(f"cannot write the ray table: {e}", folder) from None
                paths.append(Path(lut.path))
                by_sha[sha] = [WarpGeometry.build(cam if s == 0 else cam.scaled(*lut.scale_size(s)),
                                                  lut.rays(s), lut.valid(s), device) for s in range(scales)]
            geoms.append(by_sha[sha])
        return cls(list(cameras), geoms, paths)

    def __len__(self) -> int:
        return len(self.cameras)

    @property
    def num_scales(self) -> int:
        return len(self.geoms[0])

    def for_batch(self, calib: torch.Tensor | None) -> list[WarpGeometry | BatchGeometry]:
        """Per scale, the geometry of a batch whose samples have calibrations ``calib`` ``(B,)``
        (None, or a bank of one calibration: that one for every sample)."""
        if calib is None or len(self.geoms) == 1:
            return list(self.geoms[0])
        return [BatchGeometry.select([g[s] for g in self.geoms], calib) for s in range(self.num_scales)]

    def files(self) -> list[dict]:
        """``{"path", "sha256"}`` of each distinct table file trained on (sha256 of the file's bytes:
        what names the exact table in the run's ``config.toml``)."""
        out = []
        for path in self.paths:
            with open(path, "rb") as f:
                out.append({"path": str(path), "sha256": hashlib.file_digest(f, "sha256").hexdigest()})
        return out

    def nbytes(self) -> int:
        """Bytes held by the distinct geometries' tensors (every scale)."""
        seen, total = set(), 0
        for per_scale in self.geoms:
            for g in per_scale:
                for t in (g.rays, g.ray_valid, g.params, g.rays_cf, g.rays_over_z_cf, g.front):
                    if t.data_ptr() not in seen:
                        seen.add(t.data_ptr())
                        total += t.numel() * t.element_size()
        return total
