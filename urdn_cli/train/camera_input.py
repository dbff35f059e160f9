"""A run's camera input (``model.camera_input = rays``): the camera maps of its own ray table, bound to
its depth and pose networks.

The maps (``nets/camera_maps.py``) come from the run's table at every output scale, each scale from
its own rays: the table ``urdn_cli.lut.get_or_bake`` gives for the training camera with
``loss.num_scales`` scales (the one the run warps with when ``loss.resolution = native``; for a
full-resolution run, whose warp needs scale 0 only, the same content-keyed table with more scales).
Bound to the networks (``bind_camera``), they serve every batch: training's stacked frames and pose
pairs, validation, and the checkpoint's ``depth_net`` rebuilds them from the camera it records.
One calibration per run for now: per-sample maps of a many-calibration run are not wired yet.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import torch

from ..cameras import Camera
from ..errors import UserError


def run_camera_maps(cameras: Sequence[Camera], size: tuple[int, int], scales: int, folder: str | Path,
                    table: str | Path | None = None) -> list[torch.Tensor]:
    """The camera maps ``[(C, H/2^s, W/2^s)]`` for s < ``scales`` of a run's one calibration
    (``cameras`` at the training ``size``), from its table in ``folder`` (or the file ``table``,
    ``data.lut``). UserError for a run of several calibrations or a table that cannot be written."""
    from ..lut import get_or_bake
    from ..nets.camera_maps import table_maps

    distinct = len({c.geometry_sha256() for c in cameras})
    if distinct > 1:
        raise UserError(f"model.camera_input = rays trains on one calibration for now, but the split has {distinct} "
                        "(set model.camera_input = none, or train on one calibration)")
    try:
        lut = get_or_bake(cameras[0], size, scales=scales, folder=Path(folder), table=table)
    except OSError as e:
        raise UserError(f"cannot write the ray table: {e}", folder) from None
    return table_maps(lut, scales)


def bind_run_camera(depth, pose, cfg, cameras: Sequence[Camera], size: tuple[int, int]) -> None:
    """Bind the run's camera maps (``run_camera_maps`` from ``cfg``'s data.luts / data.lut and
    loss.num_scales) to the ``depth`` and ``pose`` networks (already on their device)."""
    maps = run_camera_maps(cameras, size, cfg.loss.num_scales, cfg.data.luts,
                           Path(cfg.data.lut) if cfg.data.lut else None)
    depth.bind_camera(maps)
    pose.bind_camera(maps)
