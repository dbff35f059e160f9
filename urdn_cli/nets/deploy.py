"""A checkpoint served on a camera it may never have seen (``urdn predict --calib``, ``urdn eval --checkpoint``).

**Camera-conditioned** (``arch.camera_input = rays``): any lens. The network runs at its training size
on the images' calibration scaled to it (the resize rule, docs/design.md: Conventions), fed that
camera's maps (``nets/camera_maps.py``) at every scale. The maps come from the camera's ray table:
``lut.get_or_bake`` of the calibration (native size, cut to its crop) at the checkpoint's size with
the network's scales, under training's own content key (``<luts>/auto/<model>-<W>x<H>-s<N>-<sha12>.h5``
of the camera scaled to that size; ``train/camera_input.py`` asks for the same one), so a camera a run
trained on and the same camera served later read one table. The checkpoint's own camera needs none:
its maps are bound when the network is built (``Checkpoint.depth_net``). Depth from a distance
output is distance × r_z of the same table (``ServedCameras.ray_z``).

**Camera-blind** (``camera_input = none``): only the lenses it trained on. ``blind_problem`` says why
it cannot serve a calibration: a lens model family none of its training calibrations had, or a
size whose resize to the network's stretches its pixels (``pixel_aspect``, fy/fx at the network's
size) by more than ``MAX_STRETCH`` away from every training calibration's (checked when the checkpoint
lists them, ``extra["cameras"]``, as the trainer writes: its one camera alone does not say which
aspects a run of several calibrations took). Callers refuse it (one
line, exit 2) unless ``--any-camera`` asks to run it anyway (a zero-shot baseline, not a deployment).
Another calibration of a family it knows only warns (``evaluate/predict.calibration_warning``).
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import numpy as np
import torch

from ..cameras import Camera
from ..errors import UserError

MAX_STRETCH = 0.10
"""How far (relative) a calibration's pixel aspect at the network's size may be from a training
calibration's before a camera-blind network refuses it (the 10 % of ``outputs.size_warnings``)."""
ANY_CAMERA_HELP = "run a camera-blind checkpoint on a lens it was not trained for; a baseline, not a deployment"


def training_cameras(ckpt) -> list[Camera]:
    """Every training calibration of a ``Checkpoint`` (``extra["cameras"]``, native sizes), or its one
    camera (at the training size) when it lists none. UserError naming the file when one is malformed."""
    listed = ckpt.extra.get("cameras") if isinstance(ckpt.extra, dict) else None
    if not listed:
        return [ckpt.camera_obj()]
    out = []
    for d in listed:
        try:
            out.append(Camera.from_dict(d))
        except Exception as e:  # noqa: BLE001 - a malformed calibration is one line naming the checkpoint
            raise UserError(f"bad training calibration in checkpoint: {e}", ckpt.path) from None
    return out


def families(ckpt) -> list[str]:
    """The lens model families (``Camera.model``) a checkpoint trained on, sorted."""
    return sorted({c.model for c in training_cameras(ckpt)} | {str(ckpt.camera.get("model"))})


def pixel_aspect(camera: Camera, size: Sequence[int]) -> float | None:
    """fy / fx of ``camera`` resized to ``size`` (W, H) (the polynomial model's ``aspect_ratio``), None
    for a model with neither: how the resize stretched its pixels (a square-pixel lens at its own aspect
    gives about 1; a 1392x512 lens squeezed into 128x64 gives 1.36)."""
    c = camera if (camera.width, camera.height) == tuple(size) else camera.scaled(*size)
    p = c.params
    if "fx" in p and "fy" in p and p["fx"]:
        return float(p["fy"] / p["fx"])
    return float(p["aspect_ratio"]) if "aspect_ratio" in p else None


def blind_problem(ckpt, camera: Camera) -> str | None:
    """Why the camera-blind network of ``ckpt`` cannot serve ``camera`` (the images' calibration at its
    own size, cut to its crop), or None when it can: another lens family than every training
    calibration's, or pixels stretched by the resize to the network's size (``pixel_aspect``) more than
    ``MAX_STRETCH`` away from every training calibration's (those the checkpoint lists; none listed, no
    aspect check)."""
    known = families(ckpt)
    if camera.model not in known:
        return (f"a camera-blind checkpoint (camera_input = none) trained on {', '.join(known)} cannot serve a "
                f"{camera.model} camera (another lens family); use a camera-conditioned checkpoint "
                "(model.camera_input = rays), or --any-camera to score it anyway (a baseline)")
    size = tuple(ckpt.size)
    mine = pixel_aspect(camera, size)
    listed = bool(ckpt.extra.get("cameras")) if isinstance(ckpt.extra, dict) else False
    theirs = [a for a in (pixel_aspect(c, size) for c in training_cameras(ckpt) if c.model == camera.model)
              if a is not None] if listed else []
    if mine is not None and theirs and all(abs(mine / t - 1) > MAX_STRETCH for t in theirs):
        return (f"a camera-blind checkpoint cannot take a {camera.width}x{camera.height} {camera.model} camera: "
                f"resized to the network's {size[0]}x{size[1]} its pixels are {mine:.2f}:1 (fy/fx), the "
                f"training calibrations' {', '.join(f'{t:.2f}:1' for t in sorted(set(theirs)))}; use a "
                "camera-conditioned checkpoint, or --any-camera to score it anyway (a baseline)")
    return None


def check_blind(ckpt, camera: Camera, where, any_camera: bool) -> str | None:
    """For a camera-blind ``ckpt``: UserError naming ``where`` (the calibration's file) when
    ``blind_problem`` finds one and ``any_camera`` is off; with it, the one-line warning to print
    (None when nothing is wrong, and always None for a camera-conditioned checkpoint)."""
    if ckpt.arch.get("camera_input", "none") != "none":
        return None
    problem = blind_problem(ckpt, camera)
    if problem is None:
        return None
    if not any_camera:
        raise UserError(problem, where)
    return (f"--any-camera: the camera-blind checkpoint runs on {where}'s {camera.model} "
            f"{camera.width}x{camera.height} camera it was not trained for (trained on {', '.join(families(ckpt))}): "
            "a baseline, not a deployment")


class ServedCameras:
    """The camera maps of the cameras a camera-conditioned ``Predictor`` is served on, each table read
    or baked once (``lut.get_or_bake`` in ``folder``, default training's: ``workspace.luts_folder``;
    training's content key: module docstring).

    ``maps(camera)``: ``[(1, C, H/2^s, W/2^s)]`` for s < the network's scales, on the predictor's
    device, of ``camera`` (the images' calibration at any size, cut to the crop they are) scaled to
    the predictor's size; the checkpoint's own camera gives the bound maps. ``ray_z(camera)``:
    ``(H, W)`` float32 z of each pixel's unit ray in the same table (0 where invalid).
    ``tables``: the table file of every camera baked or read (path strings)."""

    def __init__(self, predictor, folder: str | Path | None = None):
        from ..workspace import luts_folder

        self.predictor, self.folder = predictor, Path(folder) if folder is not None else luts_folder()
        self.size = tuple(predictor.size)
        self.scales = max(predictor.net.scales) + 1
        self._own = predictor.camera.geometry_sha256()
        self._maps: dict[str, list[torch.Tensor]] = {}
        self._rz: dict[str, np.ndarray] = {}
        self.tables: list[str] = []

    def served(self, camera: Camera) -> Camera:
        """``camera`` at the network's size (as the table is baked for it)."""
        return camera if (camera.width, camera.height) == self.size else camera.scaled(*self.size)

    def maps(self, camera: Camera) -> list[torch.Tensor]:
        sha = self.served(camera).geometry_sha256()
        if sha not in self._maps:
            if sha == self._own:
                self._maps[sha] = self.predictor.net.camera_slot.get()
            else:
                from .camera_maps import stored_table_maps

                try:
                    maps, path = stored_table_maps(camera, self.size, self.scales, self.folder, self.predictor.device)
                except OSError as e:
                    raise UserError(f"cannot write the ray table: {e.strerror or e}", self.folder) from None
                if path is not None:
                    self.tables.append(str(path))
                self._maps[sha] = maps
        return self._maps[sha]

    def ray_z(self, camera: Camera) -> np.ndarray:
        from .camera_maps import CHANNELS

        sha = self.served(camera).geometry_sha256()
        if sha not in self._rz:  # one array per camera, however many frames share it
            self._rz[sha] = self.maps(camera)[0][0, CHANNELS.index("ray_z")].detach().cpu().numpy().astype(np.float32)
        return self._rz[sha]


def batch_maps(per_image: Sequence[Sequence[torch.Tensor]]) -> list[torch.Tensor]:
    """Per scale, the maps of a batch from each image's ``[(1, C, h, w)]``: the one camera's
    ``(1, C, h, w)`` when every image shares it (the network tiles it), else ``(B, C, h, w)``."""
    first = per_image[0]
    if all(m is first for m in per_image):
        return list(first)
    return [torch.cat([m[s] for m in per_image]) for s in range(len(first))]


def run_batch(predictor, x: torch.Tensor, cameras: Sequence | None, start: int) -> torch.Tensor:
    """``predictor`` on the batch ``x`` ``(B, 3, H, W)`` of images ``start .. start + B``: with their camera
    maps (``batch_maps`` of ``cameras``, per image) when given, else on its own camera."""
    if cameras is None:
        return predictor(x)
    return predictor(x, batch_maps(cameras[start:start + len(x)]))
