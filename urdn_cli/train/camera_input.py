"""A run's camera input (``model.camera_input = rays``): the camera maps of its own ray tables.

The maps (``nets/camera_maps.py``) of a calibration come from its table at every output scale, each
scale from its own rays: the table ``urdn_cli.lut.get_or_bake`` gives for the camera at the training
size with ``loss.num_scales`` scales (the one the run warps with when ``loss.resolution = native``;
for a full-resolution run, whose warp needs scale 0 only, the same content-keyed table with more
scales). ``CameraBank`` holds them once per distinct geometry, on the device:

- the first training calibration's maps are bound to the depth and pose networks (``bind_camera``),
  so a run of one calibration needs nothing else, and the checkpoint rebuilds them from its camera;
- a run of several calibrations gives each batch its samples' own maps (``for_batch``, as the table
  bank gives each sample its own warp geometry): ``batch["camera_maps"]``, which the objective hands
  to both networks;
- validation runs each image with its own calibration's maps (``for_item``; a validation camera the
  run never trained on gets its table baked like any other).
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import torch

from ..cameras import Camera
from ..errors import UserError


class CameraBank:
    """Camera maps ``[(1, C, H/2^s, W/2^s)]`` (s < ``scales``) per calibration geometry, on ``device``,
    from the tables in ``folder`` (or the one file ``table``, ``data.lut``)."""

    def __init__(self, cameras: Sequence[Camera], size: tuple[int, int], scales: int, folder: str | Path,
                 device, table: str | Path | None = None):
        self.cameras, self.size, self.scales = list(cameras), (int(size[0]), int(size[1])), int(scales)
        self.folder, self.table, self.device = Path(folder), table, device
        self._by_sha: dict[str, list[torch.Tensor]] = {}
        self.per_sample = len({c.geometry_sha256() for c in self.cameras}) > 1
        self.train = [self.maps(c) for c in self.cameras]

    def maps(self, camera: Camera) -> list[torch.Tensor]:
        """The maps of ``camera`` (at the training size), its table loaded or baked once."""
        from ..nets.camera_maps import stored_table_maps

        sha = camera.geometry_sha256()
        if sha not in self._by_sha:
            try:
                mine = not self.per_sample and sha == self.cameras[0].geometry_sha256()  # data.lut is its table
                self._by_sha[sha], _ = stored_table_maps(camera, self.size, self.scales, self.folder, self.device,
                                                         table=self.table if mine else None)
            except OSError as e:
                raise UserError(f"cannot write the ray table: {e}", self.folder) from None
        return self._by_sha[sha]

    def for_batch(self, calib) -> list[torch.Tensor]:
        """Per scale, the maps of a batch whose samples have training calibrations ``calib`` ``(B,)``:
        ``(B, C, h, w)`` (``(1, C, h, w)`` when the run has one calibration)."""
        if not self.per_sample or calib is None:
            return self.train[0]
        from ..nets.camera_maps import batch_maps

        return batch_maps([[m[0] for m in maps] for maps in self.train], calib)

    def for_item(self, dataset):
        """``item -> maps`` of a dataset's items (each its own ``calib`` among ``dataset.calibrations``;
        the first training calibration's for a dataset without them, or ``dataset`` None), for validation."""
        cams = getattr(dataset, "calibrations", None) or getattr(getattr(dataset, "base", None), "calibrations", None)

        def item_maps(item: dict) -> list[torch.Tensor]:
            if not cams or "calib" not in item:
                return self.train[0]
            return self.maps(cams[int(item["calib"])])

        return item_maps


def bind_run_camera(depth, pose, cfg, cameras: Sequence[Camera], size: tuple[int, int], device) -> CameraBank:
    """The run's ``CameraBank`` (``cfg``'s data.luts / data.lut and loss.num_scales), with the first
    training calibration's maps bound to the ``depth`` and ``pose`` networks (already on ``device``)."""
    bank = CameraBank(cameras, size, cfg.loss.num_scales, cfg.data.luts, device,
                      Path(cfg.data.lut) if cfg.data.lut else None)
    depth.bind_camera(bank.train[0])
    pose.bind_camera(bank.train[0])
    return bank
