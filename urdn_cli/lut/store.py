"""The HDF5 file of a ray table (schema ``urdn-lut/1``, docs/design.md: File formats).

Root attributes: ``format`` = "urdn-lut/1", ``model``, ``calibration`` (native YAML of the camera as
given, at its own size, before crop and resize), ``calibration_sha256`` (sha256 of that text, UTF-8),
``size`` [W, H], ``num_scales``, ``urdn_version``; and, only for a table baked with a crop, ``crop``
[x0, y0, w, h] in the calibration's pixels (an addition to the schema: without it the training camera
could not be rebuilt from the embedded calibration). Groups ``scale_0 … scale_{n-1}`` hold datasets
``rays`` (H_s, W_s, 3) float32 and ``valid`` (H_s, W_s) bool, attributes ``size`` [W_s, H_s] and
``roundtrip_max_px``.

Writing goes to a temporary name in the target folder and is renamed on success, so a killed bake
never leaves a truncated file under the real name. Reading turns every problem with the file (not
HDF5, truncated, another format, missing or malformed members) into one ``UserError`` line.
"""

from __future__ import annotations

import hashlib
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..cameras import Camera
from ..errors import UserError
from ..fsutil import atomic_path
from .table import Lut

FORMAT = "urdn-lut/1"


def sha256_text(text: str) -> str:
    """sha256 hex digest of ``text`` encoded as UTF-8 (undecodable bytes read from a damaged file, held
    as surrogates, are hashed as the bytes they were: a mismatch, never an exception)."""
    return hashlib.sha256(text.encode("utf-8", "surrogateescape")).hexdigest()


def save(lut: Lut, path: str | Path) -> Path:
    """Write ``lut`` to ``path`` atomically (creating the folder); returns the path."""
    import h5py

    path = Path(path)
    calib_text = lut.calibration.to_yaml()
    with atomic_path(path) as tmp:
        with h5py.File(tmp, "w") as f:
            f.attrs["format"] = FORMAT
            f.attrs["model"] = lut.camera.model
            f.attrs["calibration"] = calib_text
            f.attrs["calibration_sha256"] = sha256_text(calib_text)
            f.attrs["size"] = np.array(lut.size, dtype=np.int64)
            f.attrs["num_scales"] = np.int64(lut.num_scales)
            f.attrs["urdn_version"] = lut.urdn_version
            if lut.crop is not None:
                f.attrs["crop"] = np.array(lut.crop, dtype=np.int64)
            for s in range(lut.num_scales):
                _write_scale(f, s, lut)
    return path


def _write_scale(f, s: int, lut: Lut) -> None:
    g = f.create_group(f"scale_{s}")
    g.create_dataset("rays", data=np.ascontiguousarray(lut.rays(s), dtype=np.float32))
    g.create_dataset("valid", data=np.ascontiguousarray(lut.valid(s), dtype=np.bool_))
    g.attrs["size"] = np.array(lut.scale_size(s), dtype=np.int64)
    g.attrs["roundtrip_max_px"] = float(lut.roundtrip_list[s])


@dataclass
class RawLut:
    """The contents of a table file as stored, before any consistency check beyond its structure."""

    path: Path
    attrs: dict
    rays: list[np.ndarray] = field(repr=False)
    valid: list[np.ndarray] = field(repr=False)
    scale_attrs: list[dict]

    @property
    def calibration_text(self) -> str:
        return self.attrs["calibration"]

    @property
    def size(self) -> tuple[int, int]:
        return tuple(int(x) for x in self.attrs["size"])  # type: ignore[return-value]

    @property
    def crop(self) -> tuple[int, int, int, int] | None:
        c = self.attrs.get("crop")
        return None if c is None else tuple(int(x) for x in c)  # type: ignore[return-value]

    def calibration(self) -> Camera:
        """The embedded calibration; UserError when it does not parse."""
        try:
            return Camera.from_yaml(self.calibration_text)
        except Exception as e:  # noqa: BLE001 - one line for the user
            raise UserError(f"embedded calibration is not valid: {e}", self.path) from None


def _attr(f, name: str, path: Path):
    if name not in f.attrs:
        raise UserError(f"not a {FORMAT} table: missing attribute {name!r}", path)
    v = f.attrs[name]
    if isinstance(v, bytes):
        v = v.decode("utf-8")
    return v


def read(path: str | Path) -> RawLut:
    """Read a table file's attributes and arrays. UserError (one line naming the file) when it is
    missing, not HDF5, truncated, of another format, or structurally wrong (members, shapes, dtypes)."""
    import h5py

    path = Path(path)
    if not path.is_file():
        raise UserError("no such table file", path)
    try:
        with h5py.File(path, "r") as f:
            fmt = f.attrs.get("format")
            if isinstance(fmt, bytes):
                fmt = fmt.decode("utf-8", "replace")
            if fmt != FORMAT:
                what = "no 'format' attribute" if fmt is None else f"format {fmt!r}"
                raise UserError(f"not a {FORMAT} table ({what})", path)
            attrs = {k: _attr(f, k, path) for k in
                     ("model", "calibration", "calibration_sha256", "size", "num_scales", "urdn_version")}
            attrs["format"] = fmt
            if "crop" in f.attrs:
                attrs["crop"] = np.asarray(f.attrs["crop"]).tolist()
                if len(attrs["crop"]) != 4:
                    raise UserError("attribute 'crop' must hold 4 integers", path)
            size = np.asarray(attrs["size"]).astype(np.int64).ravel()
            if size.shape != (2,) or (size <= 0).any():
                raise UserError(f"attribute 'size' must be [W, H], got {attrs['size']!r}", path)
            attrs["size"] = size.tolist()
            n = int(attrs["num_scales"])
            if n < 1:
                raise UserError(f"attribute 'num_scales' must be >= 1, got {n}", path)
            attrs["num_scales"] = n
            rays, valid, sattrs = [], [], []
            for s in range(n):
                name = f"scale_{s}"
                if name not in f:
                    raise UserError(f"group {name!r} is missing (num_scales = {n})", path)
                g = f[name]
                for d in ("rays", "valid"):
                    if d not in g:
                        raise UserError(f"dataset {name}/{d} is missing", path)
                w, h = int(size[0]) >> s, int(size[1]) >> s
                r = g["rays"]
                v = g["valid"]
                if r.shape != (h, w, 3) or r.dtype != np.float32:
                    raise UserError(f"{name}/rays must be float32 ({h}, {w}, 3), got {r.dtype} {r.shape}", path)
                if v.shape != (h, w) or v.dtype != np.bool_:
                    raise UserError(f"{name}/valid must be bool ({h}, {w}), got {v.dtype} {v.shape}", path)
                rays.append(r[()])
                valid.append(v[()])
                sattrs.append({
                    "size": np.asarray(g.attrs.get("size", [-1, -1])).tolist(),
                    "roundtrip_max_px": float(g.attrs.get("roundtrip_max_px", np.nan)),
                })
    except UserError:
        raise
    except (OSError, KeyError, ValueError, TypeError, RuntimeError) as e:
        msg = " ".join(str(e).split()) or e.__class__.__name__
        raise UserError(f"cannot read table (not HDF5, or truncated): {msg}", path) from None
    return RawLut(path=path, attrs=attrs, rays=rays, valid=valid, scale_attrs=sattrs)


def sha_ok(raw: RawLut) -> bool:
    """True when the embedded calibration text hashes to ``calibration_sha256``."""
    return sha256_text(raw.calibration_text) == str(raw.attrs["calibration_sha256"])


def from_raw(raw: RawLut, verify_sha: bool = True) -> Lut:
    """Build a ``Lut`` from a file's contents (UserError when the embedded calibration fails its
    sha256, unless ``verify_sha`` is False, as for ``info`` and ``check`` which report it)."""
    from .bake import training_camera

    if verify_sha and not sha_ok(raw):
        raise UserError("embedded calibration does not match its calibration_sha256 (file modified?)",
                        raw.path)
    calib = raw.calibration()
    try:
        train = training_camera(calib, raw.size, raw.crop)
    except ValueError as e:
        raise UserError(f"cannot rebuild the training camera: {e}", raw.path) from None
    return Lut(camera=train, calibration=calib, crop=raw.crop, rays_list=tuple(raw.rays),
               valid_list=tuple(raw.valid),
               roundtrip_list=tuple(a["roundtrip_max_px"] for a in raw.scale_attrs),
               urdn_version=str(raw.attrs["urdn_version"]), path=raw.path)


def load(path: str | Path, expect: Camera | None = None, size: tuple[int, int] | None = None,
         crop: tuple[int, int, int, int] | None = None) -> Lut:
    """Load a table; with ``expect`` and/or ``size``, refuse one baked for another geometry.

    Raises ``LutMismatch`` (a ValueError) naming what differs, ``UserError`` for a file that is not a
    readable ``urdn-lut/1`` table. What is compared: see ``Lut.check_matches``.
    """
    lut = from_raw(read(path))
    lut.check_matches(expect=expect, size=size, crop=crop)
    return lut
