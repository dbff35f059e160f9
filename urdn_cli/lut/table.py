"""The ``Lut`` object: per-scale unit rays and valid masks of one training camera, in memory.

Scale s of a table of size ``(W, H)`` is ``W/2^s × H/2^s``. Its camera is ``camera.scaled(W/2^s, H/2^s)``.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..cameras import Camera

#: relative tolerance when comparing camera parameters (YAML round trips floats exactly; this only
#: absorbs arithmetic done in another order by the caller, e.g. scaling then cropping)
PARAM_RTOL = 1e-9


class LutMismatch(ValueError):
    """A table belongs to another camera or size than the caller expects. The message says what differs."""


@dataclass(frozen=True)
class ScaleInfo:
    """The summary of one scale: size ``(W_s, H_s)``, valid fraction, maximum incidence angle, round trip."""

    scale: int
    size: tuple[int, int]
    valid_fraction: float
    max_incidence_deg: float
    roundtrip_max_px: float

    def to_dict(self) -> dict:
        return {
            "scale": self.scale,
            "size": list(self.size),
            "valid_fraction": self.valid_fraction,
            "max_incidence_deg": self.max_incidence_deg,
            "roundtrip_max_px": self.roundtrip_max_px,
        }


@dataclass(frozen=True)
class Lut:
    """A baked ray table.

    ``camera`` is the training camera at ``size``. ``calibration`` is the camera as it was given, at its
    own size, before crop and resize; it is embedded in the file. ``crop`` is ``(x0, y0, w, h)`` in the
    calibration's pixels, or None. ``rays_list[s]`` is float32 ``(H_s, W_s, 3)``. ``valid_list[s]`` is bool
    ``(H_s, W_s)``. ``roundtrip_list[s]`` is the largest distance in px between a valid pixel centre and
    the projection of its stored float32 ray.
    """

    camera: Camera
    calibration: Camera
    crop: tuple[int, int, int, int] | None
    rays_list: tuple[np.ndarray, ...] = field(repr=False)
    valid_list: tuple[np.ndarray, ...] = field(repr=False)
    roundtrip_list: tuple[float, ...]
    urdn_version: str = ""
    path: Path | None = None

    @property
    def size(self) -> tuple[int, int]:
        """``(W, H)`` of scale 0."""
        return (self.camera.width, self.camera.height)

    @property
    def num_scales(self) -> int:
        return len(self.rays_list)

    def _check_scale(self, s: int) -> int:
        if not isinstance(s, (int, np.integer)) or not 0 <= s < self.num_scales:
            raise IndexError(f"scale {s!r} out of range: this table has scales 0..{self.num_scales - 1}")
        return int(s)

    def rays(self, s: int = 0) -> np.ndarray:
        """Unit rays of scale ``s``, float32 ``(H_s, W_s, 3)``. Invalid pixels hold the optical axis.

        The array is the table's own, not a copy, so ``torch.from_numpy`` shares it. Don't edit it.
        """
        return self.rays_list[self._check_scale(s)]

    def valid(self, s: int = 0) -> np.ndarray:
        """Valid mask of scale ``s``, bool ``(H_s, W_s)``."""
        return self.valid_list[self._check_scale(s)]

    def scale_size(self, s: int) -> tuple[int, int]:
        """``(W_s, H_s) = (W/2^s, H/2^s)``."""
        s = self._check_scale(s)
        return (self.size[0] >> s, self.size[1] >> s)

    def scale_camera(self, s: int) -> Camera:
        """The camera of scale ``s``: ``camera.scaled(W/2^s, H/2^s)``."""
        s = self._check_scale(s)
        return self.camera if s == 0 else self.camera.scaled(*self.scale_size(s))

    def info(self, s: int) -> ScaleInfo:
        """The summary of scale ``s``, computed from the stored arrays. The round trip is the bake's."""
        rays, valid = self.rays(s), self.valid(s)
        z = rays[..., 2][valid].astype(np.float64)
        max_deg = float(np.degrees(np.arccos(np.clip(z.min(), -1.0, 1.0)))) if z.size else math.nan
        return ScaleInfo(s, self.scale_size(s), float(valid.mean()), max_deg, float(self.roundtrip_list[s]))

    def table(self) -> list[ScaleInfo]:
        """``info(s)`` for every scale."""
        return [self.info(s) for s in range(self.num_scales)]

    def check_matches(self, expect: Camera | None = None, size: tuple[int, int] | None = None,
                      crop: tuple[int, int, int, int] | None = None) -> None:
        """Raise ``LutMismatch`` unless this table is for ``size`` and for ``expect``'s geometry.

        ``expect`` at the table's size is compared as it is. At another size it is first brought to the
        table's size, after ``crop`` when given. The package docstring says how.
        """
        where = f"{self.path}: " if self.path is not None else ""
        if size is not None and tuple(int(x) for x in size) != self.size:
            raise LutMismatch(
                f"{where}table was baked for {self.size[0]}x{self.size[1]}, expected {size[0]}x{size[1]}"
            )
        if expect is None:
            return
        target = expect
        if crop is not None:
            try:
                target = target.cropped(*crop)
            except ValueError as e:
                raise LutMismatch(f"{where}{e}") from None
        if (target.width, target.height) != self.size:
            target = target.scaled(*self.size)
        problem = compare_cameras(self.camera, target)
        if problem is not None:
            hint = ""
            if crop is None and self.crop is not None and (expect.width, expect.height) != self.size:
                c = self.crop
                hint = (f" (the table was baked with crop {c[0]},{c[1]},{c[2]},{c[3]}:"
                        " pass crop= or the training camera)")
            raise LutMismatch(f"{where}table belongs to another camera: {problem}{hint}")


def training_camera(camera: Camera, size: Sequence[int],
                    crop: Sequence[int] | None = None) -> Camera:
    """``camera`` cropped to ``crop``, then resized to ``size`` ``(W, H)`` by the resize rule of docs/design.md.

    ``crop`` is ``(x0, y0, w, h)`` in the camera's own pixels, or None. The rule is in Conventions.
    ValueError for a crop that does not fit.
    """
    cam = camera.cropped(*(int(c) for c in crop)) if crop is not None else camera
    w, h = int(size[0]), int(size[1])
    if (cam.width, cam.height) != (w, h):
        cam = cam.scaled(w, h)
    return cam


def compare_cameras(have: Camera, want: Camera, rtol: float = PARAM_RTOL) -> str | None:
    """None when both cameras have the same geometry, else one phrase saying the first difference.

    The same geometry is the same model and size, with parameters within ``rtol``. ``have`` is the
    table's camera, ``want`` the expected one.
    """
    if have.model != want.model:
        return f"model {have.model} in the table vs {want.model} expected"
    if (have.width, have.height) != (want.width, want.height):
        return f"size {have.width}x{have.height} in the table vs {want.width}x{want.height} expected"
    for k in have.spec.params:
        a, b = have.params[k], want.params[k]
        if abs(a - b) > rtol * max(1.0, abs(a), abs(b)):
            return f"parameter {k} is {a!r} in the table vs {b!r} expected"
    return None
