"""The ``Camera``: one lens model with its parameters at one image size.

It is the single source of geometry for every command. Data loaders, the LUT baker, view synthesis,
LiDAR ground truth and calibration conversion all call the same ``project`` and ``unproject``. Both
take numpy arrays or torch tensors. Both return the same kind, with the same dtype and device. The
torch path is differentiable and batched over any leading shape.
"""

from __future__ import annotations

import hashlib
import math
from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np
import torch

from ..limits import MAX_SIDE
from .model import CameraModel
from .registry import MODELS, canonical

FORMAT = "urdn-camera/1"


def _as_tensor(x: Any) -> tuple[torch.Tensor, bool]:
    """``(tensor, was_numpy)``. Integer input becomes float64."""
    if isinstance(x, torch.Tensor):
        t = x
        was_np = False
    else:
        t = torch.from_numpy(np.ascontiguousarray(x))
        was_np = True
    if not t.is_floating_point():
        t = t.to(torch.float64)
    return t, was_np


def _back(t: torch.Tensor, was_np: bool):
    return t.detach().cpu().numpy() if was_np else t


@dataclass(frozen=True)
class Camera:
    """A calibrated camera. ``params`` maps canonical parameter names to floats.

    ``extrinsics`` is ``{"T_ref_from_cam": 4×4 nested list, "reference": name}``, or None. ``source`` and
    ``fit`` carry provenance, as in the native YAML of docs/design.md, File formats.
    """

    model: str
    params: dict[str, float]
    width: int
    height: int
    name: str = "camera"
    extrinsics: dict | None = None
    source: dict | None = None
    fit: dict | None = None
    _cache: dict = field(default_factory=dict, repr=False, compare=False, hash=False)

    def __post_init__(self) -> None:
        model = canonical(self.model)
        object.__setattr__(self, "model", model)
        spec = MODELS[model]
        given = dict(self.params)
        unknown = sorted(set(given) - set(spec.params))
        if unknown:
            raise ValueError(f"{model}: unknown parameter {unknown[0]} (expected {' '.join(spec.params)})")
        missing = [k for k in spec.params if k not in given]
        if missing:
            raise ValueError(f"{model}: missing parameter {missing[0]} (expected {' '.join(spec.params)})")
        try:
            vals = {k: float(given[k]) for k in spec.params}
        except (TypeError, ValueError) as e:
            raise ValueError(f"{model}: parameter values must be numbers ({e})") from None
        spec.validate(vals)
        object.__setattr__(self, "params", vals)
        for k in ("width", "height"):
            v = getattr(self, k)
            if isinstance(v, float) and v.is_integer():
                v = int(v)
            if not isinstance(v, (int, np.integer)) or isinstance(v, bool) or v <= 0:
                raise ValueError(f"{model}: {k} must be a positive integer, got {v!r}")
            if v > MAX_SIDE:  # every reader and Camera.from_dict pass here before any per-pixel array exists
                raise ValueError(f"{k} {v} is outside the limit of 1..{MAX_SIDE} px a side")
            object.__setattr__(self, k, int(v))

    # ----- geometry -----
    @property
    def spec(self) -> type[CameraModel]:
        """The model class, with its ``.params`` order and ``.aliases``."""
        return MODELS[self.model]

    def param_tensor(self, dtype: torch.dtype = torch.float64, device: Any = None) -> torch.Tensor:
        """Parameters in canonical order, shape ``(P,)``."""
        key = (dtype, str(device))
        if key not in self._cache:
            self._cache[key] = torch.tensor(
                [self.params[k] for k in self.spec.params], dtype=dtype, device=device
            )
        return self._cache[key]

    def project(self, points):
        """Points ``(..., 3)`` in the camera frame -> pixels ``(..., 2)``, valid ``(...)`` bool."""
        t, was_np = _as_tensor(points)
        uv, valid = self.spec.project(self.param_tensor(t.dtype, t.device), t)
        return _back(uv, was_np), _back(valid, was_np)

    def unproject(self, uv):
        """Pixels ``(..., 2)`` -> unit rays ``(..., 3)``, valid ``(...)`` bool."""
        t, was_np = _as_tensor(uv)
        rays, valid = self.spec.unproject(self.param_tensor(t.dtype, t.device), t)
        return _back(rays, was_np), _back(valid, was_np)

    def stored_rays(self, uv, guess=None):
        """Float64 pixels ``(..., 2)`` -> float32 rays ``(..., 3)``, valid ``(...)``, squared round trip ``(...)`` px².

        It is the model's ``stored_rays``: what a lookup table holds. ``guess`` ``(..., 3)`` holds
        approximate rays an iterative model may start from.
        """
        t, was_np = _as_tensor(uv)
        g = None if guess is None else _as_tensor(guess)[0]
        out = self.spec.stored_rays(self.param_tensor(t.dtype, t.device), t, g)
        return tuple(_back(o, was_np) for o in out)

    @property
    def max_theta(self) -> float:
        """The largest incidence angle inside the model's domain, in radians. It is a supremum."""
        return self.spec.max_theta(self.param_tensor())

    def pixel_grid(self, dtype=np.float64) -> np.ndarray:
        """Every pixel centre as ``(u, v)``, ``(H, W, 2)``."""
        u, v = np.meshgrid(np.arange(self.width, dtype=dtype), np.arange(self.height, dtype=dtype))
        return np.stack([u, v], -1)

    # ----- derived cameras -----
    def with_params(self, **changes: float) -> Camera:
        """The same camera with some parameters changed."""
        return replace(self, params={**self.params, **changes}, _cache={})

    def scaled(self, width: int, height: int) -> Camera:
        """The same lens at another resolution: ``u' = (u + 0.5)·W'/W − 0.5``, and v likewise."""
        sx, sy = width / self.width, height / self.height
        p = self.spec.scale_params(self.params, sx, sy)
        return replace(self, params=p, width=int(width), height=int(height), fit=None, _cache={})

    def cropped(self, x0: int, y0: int, width: int, height: int) -> Camera:
        """The window ``[x0, x0+width) × [y0, y0+height)`` of the image, as a camera of its own."""
        if x0 < 0 or y0 < 0 or x0 + width > self.width or y0 + height > self.height or width <= 0 or height <= 0:
            raise ValueError(
                f"crop {x0},{y0},{width},{height} does not fit inside the {self.width}x{self.height} image"
            )
        p = dict(self.params)
        p["cx"] -= x0
        p["cy"] -= y0
        return replace(self, params=p, width=int(width), height=int(height), fit=None, _cache={})

    def fov_deg(self) -> dict[str, float]:
        """Horizontal, vertical and diagonal field of view in degrees, through the principal point.

        Each is the angle between the rays of two opposite image edges. An invalid edge gives nan.
        """
        cx, cy = self.params["cx"], self.params["cy"]
        w, h = self.width - 1, self.height - 1
        pairs = {
            "horizontal": ([0.0 - 0.5, cy], [w + 0.5, cy]),
            "vertical": ([cx, -0.5], [cx, h + 0.5]),
            "diagonal": ([-0.5, -0.5], [w + 0.5, h + 0.5]),
        }
        out = {}
        for k, (a, b) in pairs.items():
            rays, valid = self.unproject(np.array([a, b], dtype=np.float64))
            if valid.all():
                c = rays[..., 2]
                # the angle spanned: each edge's incidence angle, summed across the axis
                ang = np.arccos(np.clip(c, -1, 1)).sum()
                out[k] = float(np.degrees(ang))
            else:
                out[k] = math.nan
        return out

    # ----- serialisation -----
    def to_dict(self) -> dict:
        """The native calibration mapping, ``format: urdn-camera/1``."""
        d: dict[str, Any] = {
            "format": FORMAT,
            "name": self.name,
            "model": self.model,
            "width": self.width,
            "height": self.height,
            "params": {k: float(self.params[k]) for k in self.spec.params},
        }
        if self.extrinsics is not None:
            d["extrinsics"] = self.extrinsics
        if self.source is not None:
            d["source"] = self.source
        if self.fit is not None:
            d["fit"] = self.fit
        return d

    @classmethod
    def from_dict(cls, d: dict) -> Camera:
        """Inverse of ``to_dict``; ValueError naming the missing or bad key."""
        if not isinstance(d, dict):
            raise ValueError("calibration must be a mapping")
        fmt = d.get("format", FORMAT)
        if fmt != FORMAT:
            raise ValueError(f"unsupported format {fmt!r} (expected {FORMAT})")
        for k in ("model", "width", "height", "params"):
            if k not in d:
                raise ValueError(f"missing key {k!r}")
        if not isinstance(d["params"], dict):
            raise ValueError("'params' must be a mapping of name: value")
        return cls(
            model=d["model"],
            params=d["params"],
            width=d["width"],
            height=d["height"],
            name=str(d.get("name", "camera")),
            extrinsics=d.get("extrinsics"),
            source=d.get("source"),
            fit=d.get("fit"),
        )

    def to_yaml(self) -> str:
        """Native YAML text, with full float precision and a stable key order."""
        import yaml

        return yaml.safe_dump(self.to_dict(), sort_keys=False, default_flow_style=None)

    @classmethod
    def from_yaml(cls, text: str) -> Camera:
        import yaml

        return cls.from_dict(yaml.safe_load(text))

    def geometry_sha256(self) -> str:
        """The sha256 of the geometry alone: model, size and parameters. Name and provenance do not enter it."""
        core = {"model": self.model, "width": self.width, "height": self.height,
                "params": [repr(float(self.params[k])) for k in self.spec.params]}
        return hashlib.sha256(repr(core).encode()).hexdigest()


def create(model: str, width: int, height: int, name: str = "camera", **params: float) -> Camera:
    """``create("double_sphere", width=752, height=480, fx=..., ..., alpha=...)``."""
    return Camera(model=model, params=params, width=width, height=height, name=name)
