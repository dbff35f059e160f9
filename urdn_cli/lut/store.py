"""The HDF5 file of a ray table: schema ``urdn-lut/1`` of docs/design.md, File formats.

Root attributes:

- ``format`` = "urdn-lut/1", ``model``, ``size`` ``[W, H]``, ``num_scales`` and ``urdn_version``;
- ``calibration``: the native YAML of the camera as given, at its own size, before crop and resize;
- ``calibration_sha256``: the sha256 of that text, UTF-8;
- ``crop`` ``[x0, y0, w, h]`` in the calibration's pixels, only for a table baked with a crop. It is
  an addition to the schema. Without it the training camera could not be rebuilt from the embedded
  calibration.

Groups ``scale_0 … scale_{n-1}`` hold datasets ``rays`` ``(H_s, W_s, 3)`` float32 and ``valid``
``(H_s, W_s)`` bool. Their attributes are ``size`` ``[W_s, H_s]`` and ``roundtrip_max_px``.

Writing goes to a temporary name in the target folder, renamed on success. So a killed bake never
leaves a truncated file under the real name. Reading turns every problem with the file into one
``UserError`` line: not HDF5, truncated, another format, missing or malformed members. It reads
nothing outside the file, and nothing beyond the schema's bounds: ``h5safe`` checks the metadata first.
"""

from __future__ import annotations

import hashlib
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..cameras import Camera
from ..errors import UserError
from ..fsutil import atomic_path
from ..limits import MAX_TABLE_PIXELS, check_table_size
from .h5safe import attr, check_file, check_size, dataset
from .table import Lut, training_camera

FORMAT = "urdn-lut/1"


def sha256_text(text: str) -> str:
    """The sha256 hex digest of ``text`` encoded as UTF-8.

    Undecodable bytes read from a damaged file are held as surrogates. They are hashed as the bytes they
    were: a mismatch, never an exception.
    """
    return hashlib.sha256(text.encode("utf-8", "surrogateescape")).hexdigest()


def save(lut: Lut, path: str | Path) -> Path:
    """Write ``lut`` to ``path`` atomically, creating the folder. Returns the path.

    The HDF5 file is built in memory and written in one piece. So a full disk or a file-size limit is one
    OSError naming ``path``. HDF5 writing to disk reports it from its destructors, or crashes.
    """
    import io

    import h5py

    path = Path(path)
    calib_text = lut.calibration.to_yaml()
    buf = io.BytesIO()
    with atomic_path(path) as tmp:
        with h5py.File(buf, "w") as f:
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
        tmp.write_bytes(buf.getbuffer())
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


#: largest table file read: the largest table (``MAX_TABLE_PIXELS``, every scale) is ~17.4 B a pixel
MAX_TABLE_BYTES = 20 * MAX_TABLE_PIXELS + (16 << 20)
#: most scales a table may declare (16384 px halves to 1 px in 14 steps)
MAX_SCALES = 15


def _attr(f, name: str, path: Path, max_elems: int = 16):
    v = attr(f, name, path, max_elems)
    if v is None:
        raise UserError(f"not a {FORMAT} table: missing attribute {name!r}", path)
    return v


def read(path: str | Path) -> RawLut:
    """Read a table file's attributes and arrays. UserError, one line naming the file, when it is bad.

    It is bad when it is missing, not a regular file, over ``MAX_TABLE_BYTES``, not HDF5, truncated, or
    of another format. It is bad when it is structurally wrong: members, shapes, dtypes. It is bad over
    ``MAX_TABLE_PIXELS``, or when it would read outside itself: external storage or links, virtual
    datasets, compression or plugin filters, as ``h5safe`` checks. Every check runs on metadata before
    any dataset is read.
    """
    import h5py

    path = Path(path)
    if not path.exists():
        raise UserError("no such table file", path)
    check_size(path, MAX_TABLE_BYTES, "a table file")
    try:
        with h5py.File(path, "r") as f:
            fmt = attr(f, "format", path)
            if fmt != FORMAT:
                what = "no 'format' attribute" if fmt is None else f"format {fmt!r}"
                raise UserError(f"not a {FORMAT} table ({what})", path)
            check_file(f, path)
            attrs = {k: _attr(f, k, path) for k in
                     ("model", "calibration", "calibration_sha256", "size", "num_scales", "urdn_version")}
            attrs["format"] = fmt
            if "crop" in f.attrs:
                attrs["crop"] = np.asarray(_attr(f, "crop", path)).tolist()
                if np.ndim(attrs["crop"]) != 1 or len(attrs["crop"]) != 4:
                    raise UserError("attribute 'crop' must hold 4 integers", path)
            size = np.asarray(attrs["size"]).astype(np.int64).ravel()
            if size.shape != (2,) or (size <= 0).any():
                raise UserError(f"attribute 'size' must be [W, H], got {attrs['size']!r}", path)
            check_table_size(size.tolist(), f"{path}: attribute 'size'")
            attrs["size"] = size.tolist()
            n = int(np.asarray(attrs["num_scales"]).ravel()[0]) if np.size(attrs["num_scales"]) == 1 else 0
            if not 1 <= n <= MAX_SCALES or (int(size[0]) >> (n - 1)) < 1 or (int(size[1]) >> (n - 1)) < 1:
                raise UserError(f"attribute 'num_scales' must be 1..{MAX_SCALES} and leave every scale at "
                                f"least 1 px, got {attrs['num_scales']!r}", path)
            attrs["num_scales"] = n
            groups = []
            for s in range(n):
                name = f"scale_{s}"
                g = f.get(name)
                if g is None:
                    raise UserError(f"group {name!r} is missing (num_scales = {n})", path)
                if not isinstance(g, h5py.Group):
                    raise UserError(f"{name} must be a group", path)
                groups.append(g)
            rays, valid, sattrs = [], [], []
            for s, g in enumerate(groups):
                name = f"scale_{s}"
                w, h = int(size[0]) >> s, int(size[1]) >> s
                rays.append(dataset(g, "rays", (h, w, 3), np.float32, path, f"{name}/rays"))
                valid.append(dataset(g, "valid", (h, w), np.bool_, path, f"{name}/valid"))
                ssize = attr(g, "size", path, where=f"{name}/size")
                rt = attr(g, "roundtrip_max_px", path, where=f"{name}/roundtrip_max_px")
                sattrs.append({
                    "size": np.asarray([-1, -1] if ssize is None else ssize).tolist(),
                    "roundtrip_max_px": float(np.nan if rt is None else np.asarray(rt).ravel()[0]),
                })
    except UserError:
        raise
    except (OSError, KeyError, ValueError, TypeError, RuntimeError, IndexError) as e:
        msg = " ".join(str(e).split()) or e.__class__.__name__
        raise UserError(f"cannot read table (not HDF5, or truncated): {msg}", path) from None
    return RawLut(path=path, attrs=attrs, rays=rays, valid=valid, scale_attrs=sattrs)


def sha_ok(raw: RawLut) -> bool:
    """True when the embedded calibration text hashes to ``calibration_sha256``."""
    return sha256_text(raw.calibration_text) == str(raw.attrs["calibration_sha256"])


def from_raw(raw: RawLut, verify_sha: bool = True) -> Lut:
    """Build a ``Lut`` from a file's contents.

    UserError when the embedded calibration fails its sha256, unless ``verify_sha`` is False. ``info``
    and ``check`` pass False: they report it.
    """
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
    """Load a table. With ``expect`` or ``size``, refuse one baked for another geometry.

    Raises ``LutMismatch``, a ValueError, naming what differs. Raises ``UserError`` for a file that is not
    a readable ``urdn-lut/1`` table. ``Lut.check_matches`` says what is compared.
    """
    lut = from_raw(read(path))
    lut.check_matches(expect=expect, size=size, crop=crop)
    return lut
