"""``Checkpoint``: the one schema of a training checkpoint, and the only way urdn reads or writes one.

A checkpoint file is ``torch.save`` of a dict that holds **plain data only**: tensors, numbers,
strings, booleans, None, lists/tuples and dicts of those. It is read with
``torch.load(..., weights_only=True)``, which never runs code from the file; anything else in it
(a pickled object, a function reference) is refused with one line before a single field is used.

Schema ``urdn-checkpoint`` version 2 (``format`` = "urdn-checkpoint", ``schema_version`` = 2; version 1
files, ``format`` = "urdn-checkpoint/1", are read too when they are plain data):

- ``config`` dict (the resolved TrainConfig), ``camera`` dict (``Camera.to_dict`` at the training
  size), ``camera_sha256`` str (``Camera.geometry_sha256``: model, size and parameters, not the file
  it was read from; what ``--resume`` compares),
  ``size`` [W, H], ``output`` "depth" | "distance", ``depth_range`` [min, max] metres,
  ``scale_ambiguous`` bool, ``arch`` {encoder_layers, super_resolution, scales, pose_layers,
  camera_input ("none" when absent, or "rays": the networks take camera maps, ``nets/camera_maps.py``),
  width (the networks' channel multiplier, ``model.width``; 1.0 when absent, as every file before it)};
- ``models`` {"depth": state dict, "pose": state dict (absent in ``model.pt``)};
- ``step``, ``epoch``, ``batch_in_epoch`` ints, ``counters`` {name: int};
- full (resumable) checkpoints only: ``optimizer`` (Ranger + Lookahead state dict), ``scheduler``
  (one-cycle state dict) and ``rng`` {"torch": uint8 tensor, "numpy": {"bit_generator", "key" int64
  tensor (624,), "pos", "has_gauss", "cached_gaussian"}, "python": [version, [625 ints], gauss_next]};
- any other plain-data key (e.g. ``cameras``, every training calibration) is kept in ``extra``.

``last.pt`` is full; ``model.pt`` and ``epoch_NNN.pt`` are light (no optimiser, scheduler or RNG;
``model.pt`` also has no pose network): what predict, eval and export need.
"""

from __future__ import annotations

import io
import math
import pickle
import random
import warnings
from collections.abc import Mapping
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np
import torch

from ..errors import UserError
from ..fsutil import atomic_path
from .weights_check import error_line, non_finite, python_object

FORMAT = "urdn-checkpoint"
SCHEMA_VERSION = 2
LEGACY_FORMATS = {"urdn-checkpoint/1": 1}
MAX_SIDE = 16384
ENCODER_LAYERS = (18, 34, 50)
OUTPUTS = ("depth", "distance")
MIN_WIDTH, MAX_WIDTH = 0.0625, 4.0  # arch.width, model.width's bounds

_PLAIN_SCALARS = (bool, int, float, str, type(None))
_KNOWN = {"format", "schema_version", "config", "camera", "camera_sha256", "size", "output", "depth_range",
          "scale_ambiguous", "arch", "models", "step", "epoch", "batch_in_epoch", "counters", "optimizer",
          "scheduler", "rng"}


def check_plain(obj: Any, where: str = "checkpoint") -> None:
    """Raise ValueError naming the first member of ``obj`` that is not plain data (tensor, number,
    string, bool, None, list/tuple, dict with str/int keys)."""
    stack = [(where, obj)]
    while stack:
        name, o = stack.pop()
        if isinstance(o, torch.Tensor):
            if type(o) is not torch.Tensor and not isinstance(o, torch.nn.Parameter):
                raise ValueError(f"{name} is a {type(o).__name__}, not a plain tensor")
            continue
        if isinstance(o, _PLAIN_SCALARS) and not isinstance(o, np.generic):  # np.float64 subclasses float
            continue
        if isinstance(o, list | tuple):
            stack.extend((f"{name}[{i}]", v) for i, v in enumerate(o))
            continue
        if isinstance(o, dict):
            for k, v in o.items():
                if not isinstance(k, str | int) or isinstance(k, bool):
                    raise ValueError(f"{name} has a key of type {type(k).__name__}")
                stack.append((f"{name}.{k}", v))
            continue
        raise ValueError(f"{name} is a {type(o).__name__}, not plain data")


def to_plain(obj: Any) -> Any:
    """``obj`` with numpy scalars as Python numbers and numpy arrays as tensors (what a camera's
    extrinsics or a config may hold); everything else as it is (dicts and lists rebuilt)."""
    if isinstance(obj, np.generic):  # before the scalars: np.float64 is a float subclass
        return obj.item()
    if isinstance(obj, torch.Tensor) or isinstance(obj, _PLAIN_SCALARS):
        return obj
    if isinstance(obj, np.ndarray):
        return torch.from_numpy(np.ascontiguousarray(obj))
    if isinstance(obj, dict):
        return {k: to_plain(v) for k, v in obj.items()}
    if isinstance(obj, list | tuple):
        return type(obj)(to_plain(v) for v in obj)
    return obj


# ----- RNG state as plain data -----
def rng_state() -> dict:
    """The torch, numpy (legacy global) and python RNG states as plain data."""
    bitgen, key, pos, has_gauss, cached = np.random.get_state()  # noqa: NPY002 - datasets use it
    version, internal, gauss_next = random.getstate()
    return {
        "torch": torch.get_rng_state(),
        "numpy": {"bit_generator": str(bitgen), "key": torch.from_numpy(np.asarray(key, np.int64)),
                  "pos": int(pos), "has_gauss": int(has_gauss), "cached_gaussian": float(cached)},
        "python": [int(version), [int(x) for x in internal], gauss_next],
    }


def set_rng_state(rng: Mapping) -> None:
    """Restore what ``rng_state`` returned (ValueError when it is malformed)."""
    try:
        torch.set_rng_state(rng["torch"].cpu())
        n = rng["numpy"]
        np.random.set_state((str(n["bit_generator"]), n["key"].numpy().astype(np.uint32),  # noqa: NPY002
                             int(n["pos"]), int(n["has_gauss"]), float(n["cached_gaussian"])))
        version, internal, gauss_next = rng["python"]
        random.setstate((int(version), tuple(int(x) for x in internal), gauss_next))
    except (KeyError, TypeError, ValueError, AttributeError, RuntimeError) as e:
        raise ValueError(f"malformed rng state: {e}") from None


@dataclass
class Checkpoint:
    """A checkpoint's contents (see the module docstring for the schema).

    ``models["depth"]`` is the depth network's state dict (name -> tensor). ``optimizer``,
    ``scheduler`` and ``rng`` are None in a light checkpoint. ``path`` is where it was read from.
    """

    config: dict
    camera: dict
    size: tuple[int, int]
    output: str
    depth_range: tuple[float, float]
    arch: dict
    models: dict
    scale_ambiguous: bool = False
    camera_sha256: str = ""
    step: int = 0
    epoch: int = 0
    batch_in_epoch: int = 0
    counters: dict = field(default_factory=dict)
    optimizer: dict | None = None
    scheduler: dict | None = None
    rng: dict | None = None
    extra: dict = field(default_factory=dict)
    schema_version: int = SCHEMA_VERSION
    path: Path | None = None

    # ----- views -----
    @property
    def resumable(self) -> bool:
        return self.optimizer is not None and self.scheduler is not None and self.rng is not None

    def light(self, pose: bool = True) -> Checkpoint:
        """Weights, camera, size, config and arch only (``pose=False``: the depth network only)."""
        models = dict(self.models) if pose else {"depth": self.models["depth"]}
        return replace(self, models=models, optimizer=None, scheduler=None, rng=None)

    def to_dict(self) -> dict:
        d = {
            **self.extra,
            "format": FORMAT, "schema_version": SCHEMA_VERSION,
            "config": self.config, "camera": self.camera, "camera_sha256": self.camera_sha256,
            "size": [int(self.size[0]), int(self.size[1])], "output": self.output,
            "depth_range": [float(self.depth_range[0]), float(self.depth_range[1])],
            "scale_ambiguous": bool(self.scale_ambiguous), "arch": self.arch, "models": self.models,
            "step": int(self.step), "epoch": int(self.epoch), "batch_in_epoch": int(self.batch_in_epoch),
            "counters": {k: int(v) for k, v in self.counters.items()},
        }
        for k in ("optimizer", "scheduler", "rng"):
            if getattr(self, k) is not None:
                d[k] = getattr(self, k)
        return d

    def camera_obj(self):
        """The training ``Camera`` (UserError naming the file when the stored one is not valid)."""
        from ..cameras import Camera

        try:
            return Camera.from_dict(self.camera)
        except Exception as e:  # noqa: BLE001 - any malformed camera is one line for the user
            raise UserError(f"bad camera in checkpoint: {e}", self.path) from None

    def depth_net(self, device="cpu"):
        """The ``DepthNet`` of ``arch`` with ``models["depth"]`` loaded, in eval mode, on ``device``. A
        camera-conditioned one (``camera_input = rays``) has the maps of the checkpoint's camera bound,
        from its ray table baked in memory (``nets/camera_maps.camera_table_maps``; nothing written)."""
        from .depth_net import DepthNet

        a = self.arch
        camera_input = a.get("camera_input", "none")
        net = DepthNet(num_layers=int(a["encoder_layers"]), output=self.output, depth_range=self.depth_range,
                       super_resolution=bool(a["super_resolution"]), scales=tuple(a["scales"]), init_depth=None,
                       camera_input=camera_input, width=float(a["width"]))
        load_weights(net, self.models["depth"], "depth", self.path)
        if camera_input != "none":
            from .camera_maps import camera_table_maps

            net.bind_camera(camera_table_maps(self.camera_obj(), self.size, max(a["scales"]) + 1))
        return net.to(device).eval()

    # ----- files -----
    def save(self, path: str | Path) -> Path:
        """Write atomically (a temporary name beside ``path``, renamed on success)."""
        d = to_plain(self.to_dict())
        check_plain(d)
        buf = io.BytesIO()  # in memory, then one write: torch's own file writer fails with a RuntimeError
        torch.save(d, buf)  # (or aborts) on a full disk or a file-size limit, naming neither
        with atomic_path(path, suffix=".pt") as tmp:
            tmp.write_bytes(buf.getbuffer())
        return Path(path)

    @classmethod
    def from_dict(cls, d: Any, path: str | Path | None = None) -> Checkpoint:
        """Validate a loaded dict; UserError (one line naming ``path``) when it does not fit the schema."""
        where = Path(path) if path is not None else None

        def bad(msg: str) -> UserError:
            return UserError(f"not a usable urdn checkpoint: {msg}", where)

        if not isinstance(d, dict):
            raise bad(f"it holds a {type(d).__name__}, not a dict")
        fmt = d.get("format")
        if fmt == FORMAT:
            version = d.get("schema_version")
            if not isinstance(version, int) or isinstance(version, bool) or version < 1:
                raise bad(f"schema_version must be a positive integer, got {version!r}")
            if version > SCHEMA_VERSION:
                raise UserError(f"checkpoint schema version {version} is newer than this urdn reads "
                                f"(up to {SCHEMA_VERSION}); upgrade urdn", where)
        elif fmt in LEGACY_FORMATS:
            version = LEGACY_FORMATS[fmt]
        else:
            raise bad("no 'format' field" if fmt is None else f"format {fmt!r}")
        try:
            check_plain(d)
        except ValueError as e:
            raise bad(str(e)) from None
        for k in ("camera", "size", "output", "depth_range", "models"):
            if k not in d:
                raise bad(f"missing {k!r}")
        models = d["models"]
        if not isinstance(models, dict) or not isinstance(models.get("depth"), dict):
            raise bad("no models.depth state dict")
        for name, sd in models.items():
            if not isinstance(sd, dict) or not all(isinstance(v, torch.Tensor) for v in sd.values()):
                raise bad(f"models.{name} is not a state dict (name -> tensor)")
        for name, sd in models.items():
            key = non_finite(sd)
            if key is not None:
                raise UserError(f"refused: the {name} weights hold NaN or infinity ({key}); a diverged or "
                                "corrupt run predicts nothing but NaN", where)
        size = d["size"]
        if (not isinstance(size, list | tuple) or len(size) != 2
                or not all(isinstance(x, int) and not isinstance(x, bool) for x in size)):
            raise bad(f"size must be [W, H] integers, got {size!r}")
        if not all(0 < x <= MAX_SIDE for x in size):
            raise bad(f"size {size[0]}x{size[1]} is outside 1..{MAX_SIDE} px a side")
        if d["output"] not in OUTPUTS:
            raise bad(f"output must be one of {', '.join(OUTPUTS)}, got {d['output']!r}")
        rng = d["depth_range"]
        if (not isinstance(rng, list | tuple) or len(rng) != 2
                or not all(isinstance(x, int | float) and not isinstance(x, bool) and math.isfinite(x) for x in rng)
                or not 0 < rng[0] < rng[1]):
            raise bad(f"depth_range must be [min, max] with 0 < min < max, got {rng!r}")
        arch = dict(d.get("arch") or {})
        arch.setdefault("encoder_layers", 18)
        arch.setdefault("super_resolution", True)
        arch.setdefault("scales", [0, 1, 2, 3])
        arch.setdefault("pose_layers", 18)
        arch.setdefault("camera_input", "none")
        arch.setdefault("width", 1.0)
        from .camconv import CAMERA_INPUTS

        if arch["camera_input"] not in CAMERA_INPUTS:
            raise bad(f"arch.camera_input must be one of {', '.join(CAMERA_INPUTS)}, got {arch['camera_input']!r}")
        if arch["encoder_layers"] not in ENCODER_LAYERS or isinstance(arch["encoder_layers"], bool):
            raise bad(f"unknown architecture: encoder_layers = {arch['encoder_layers']!r} "
                      f"(this urdn builds {', '.join(map(str, ENCODER_LAYERS))})")
        w = arch["width"]
        if not isinstance(w, int | float) or isinstance(w, bool) or not MIN_WIDTH <= w <= MAX_WIDTH:
            raise bad(f"arch.width must be a number in [{MIN_WIDTH:g}, {MAX_WIDTH:g}], got {w!r}")
        sc = arch["scales"]
        if (not isinstance(sc, list | tuple) or not sc
                or not all(isinstance(s, int) and not isinstance(s, bool) and 0 <= s <= 5 for s in sc)):
            raise bad(f"arch.scales must be a list of scale indices 0..5, got {sc!r}")
        if not isinstance(arch["super_resolution"], bool):
            raise bad(f"arch.super_resolution must be true or false, got {arch['super_resolution']!r}")
        if not isinstance(d["camera"], dict):
            raise bad("camera must be a dict")
        ints = {}
        for k in ("step", "epoch", "batch_in_epoch"):
            v = d.get(k, 0)
            if not isinstance(v, int) or isinstance(v, bool) or v < 0:
                raise bad(f"{k} must be a non-negative integer, got {v!r}")
            ints[k] = v
        counters = d.get("counters") or {}
        if not isinstance(counters, dict) or not all(isinstance(v, int) for v in counters.values()):
            raise bad("counters must map names to integers")
        config = d.get("config") or {}
        if not isinstance(config, dict):
            raise bad("config must be a dict")
        opt, sched, rng_state_ = d.get("optimizer"), d.get("scheduler"), d.get("rng")
        if opt is not None and not isinstance(opt, dict) or sched is not None and not isinstance(sched, dict):
            raise bad("optimizer and scheduler must be state dicts")
        if rng_state_ is not None and not (isinstance(rng_state_, dict) and isinstance(rng_state_.get("numpy"), dict)):
            raise bad("rng must be the plain-data RNG state of schema version 2")
        return cls(config=config, camera=d["camera"], size=(size[0], size[1]), output=d["output"],
                   depth_range=(float(rng[0]), float(rng[1])), arch=arch, models=models,
                   scale_ambiguous=bool(d.get("scale_ambiguous", False)),
                   camera_sha256=str(d.get("camera_sha256", "")), counters=dict(counters),
                   optimizer=opt, scheduler=sched, rng=rng_state_, schema_version=version, path=where,
                   extra={k: v for k, v in d.items() if k not in _KNOWN}, **ints)


def load_weights(module: torch.nn.Module, state: dict, what: str, path: Path | None) -> None:
    """``module.load_state_dict(state)``; UserError with a short summary of what does not fit."""
    result = module.load_state_dict(state, strict=False) if _shapes_fit(module, state, what, path) else None
    if result is not None and (result.missing_keys or result.unexpected_keys):
        parts = []
        if result.missing_keys:
            parts.append(f"{len(result.missing_keys)} missing (e.g. {result.missing_keys[0]})")
        if result.unexpected_keys:
            parts.append(f"{len(result.unexpected_keys)} unexpected (e.g. {result.unexpected_keys[0]})")
        raise UserError(f"the {what} weights do not fit the architecture: {'; '.join(parts)}", path)


def _shapes_fit(module: torch.nn.Module, state: dict, what: str, path: Path | None) -> bool:
    own = module.state_dict()
    for k, v in state.items():
        if k in own and tuple(own[k].shape) != tuple(v.shape):
            raise UserError(f"the {what} weights do not fit the architecture: {k} is {tuple(v.shape)}, "
                            f"the network has {tuple(own[k].shape)}", path)
    return True


def load_checkpoint(path: str | Path, device: str | torch.device = "cpu") -> Checkpoint:
    """Read and validate a checkpoint file (``last.pt``, ``model.pt`` or ``epoch_NNN.pt``).

    Only ``torch.load(weights_only=True)``: a file holding anything but plain data is refused
    before its contents are used. UserError (one line naming ``path``) for a missing, truncated,
    garbage, non-plain, newer-schema or malformed file, for a FIFO, device or folder, and for a zip
    whose members declare more than ``inputs.MAX_CHECKPOINT_BYTES`` uncompressed (checked on the
    central directory before torch inflates anything; ``torch.save`` writes zip files only).
    """
    import zipfile

    from ..inputs import MAX_CHECKPOINT_BYTES, check_zip, regular_file

    path = Path(path)
    if not path.exists():
        raise UserError("checkpoint not found", path)
    regular_file(path, "checkpoint", None)
    try:
        is_zip = zipfile.is_zipfile(path)
    except OSError as e:
        raise UserError(f"cannot read checkpoint: {e.strerror or e.__class__.__name__}", path) from None
    except zipfile.BadZipFile as e:  # is_zipfile raises it on some damaged end records (Python 3.11)
        raise UserError(f"cannot read checkpoint (damaged zip archive): {e}", path) from None
    if not is_zip:
        raise UserError("cannot read checkpoint (truncated or not a torch file): no zip archive", path)
    check_zip(path, "checkpoint", MAX_CHECKPOINT_BYTES, max_ratio=64)
    try:
        with warnings.catch_warnings():  # torch warns about odd pickle protocols in garbage: one line is ours
            warnings.simplefilter("ignore")
            d = torch.load(path, map_location=device, weights_only=True)
    except pickle.UnpicklingError as e:
        if python_object(e) is None:
            raise UserError(f"cannot read checkpoint (not a torch file): {error_line(e)}", path) from None
        raise UserError(f"refused: {error_line(e)}; a urdn checkpoint holds only tensors, numbers, "
                        "strings, lists and dicts", path) from None
    except Exception as e:  # noqa: BLE001 - truncated zip, garbage, empty file: all one line
        raise UserError(f"cannot read checkpoint (truncated or not a torch file): {error_line(e)}", path) from None
    return Checkpoint.from_dict(d, path)
