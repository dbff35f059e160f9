"""The format registry: detection from content, lookup by name, which formats can hold a camera."""

from __future__ import annotations

import json
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

from ..cameras import Camera
from ..errors import UserError

Reader = Callable[[Path, str, "str | None", bool], Camera]


@dataclass(frozen=True)
class Format:
    """One calibration file format: ``read(path, text, camera_id, rectified)`` (``read_camera`` refuses
    ``rectified`` for every format but KITTI, so readers need not), ``write(camera) -> text``,
    ``can_hold(camera) -> None | reason``."""

    name: str
    description: str
    read: Reader
    write: Callable[[Camera], str] | None
    can_hold: Callable[[Camera], str | None]
    holds: tuple[str, ...] = ()


#: (format name, module name, writer attribute, description); a module holds ``read``, ``can_hold``
_TABLE = (
    ("native", "native", "write", "urdn-camera/1 YAML"),
    ("kitti", "kitti", "write", "KITTI raw calib_cam_to_cam.txt"),
    ("woodscape", "woodscape", "write", "WoodScape calibration JSON"),
    ("opencv-yaml", "opencv", "write_yaml", "OpenCV FileStorage YAML"),
    ("opencv-xml", "opencv", "write_xml", "OpenCV FileStorage XML"),
    ("kalibr", "kalibr", "write", "Kalibr camchain YAML"),
    ("basalt", "basalt", "write", "Basalt calibration JSON"),
    ("colmap", "colmap", "write", "COLMAP cameras.txt"),
)
FORMATS: dict[str, Format] = {}
_ALIASES = {"opencv": "opencv-yaml", "opencv_yaml": "opencv-yaml", "opencv_xml": "opencv-xml",
            "yaml": "native", "urdn": "native", "camchain": "kalibr", "kitti-raw": "kitti"}


def _fill() -> dict[str, Format]:
    if not FORMATS:
        import importlib

        for name, mod, writer, desc in _TABLE:
            try:
                m = importlib.import_module(f"{__package__}.{mod}")
            except ModuleNotFoundError:
                continue
            FORMATS[name] = Format(name, desc, m.read, getattr(m, writer), m.can_hold, tuple(m.HOLDS))
    return FORMATS


def format_names() -> list[str]:
    return list(_fill())


def get_format(name: str) -> Format:
    """Format by name or alias; UserError listing the known ones."""
    reg = _fill()
    key = str(name).strip().lower()
    key = _ALIASES.get(key, key)
    if key not in reg:
        raise UserError(f"unknown calibration format {name!r}; known: {', '.join(reg)}")
    return reg[key]


def writable_formats(camera: Camera) -> list[str]:
    """Names of the formats whose writer can hold ``camera`` (native always first)."""
    return [f.name for f in _fill().values() if f.write is not None and f.can_hold(camera) is None]


def check_model(fmt: str, model: str) -> None:
    """UserError, before any work, when format ``fmt`` cannot hold a ``model`` camera at all."""
    spec = get_format(fmt)
    if model not in spec.holds:
        can = [f.name for f in _fill().values() if model in f.holds]
        raise UserError(f"--format {spec.name} cannot hold a {model} camera; formats that can: {', '.join(can)}")


def read_text(path: Path) -> str:
    """The file's text; UserError for a missing, empty, binary or non-UTF-8 file."""
    try:
        data = path.read_bytes()
    except IsADirectoryError:
        raise UserError("is a folder, not a calibration file", path) from None
    except OSError as e:
        raise UserError(f"cannot read calibration: {e.strerror or e.__class__.__name__}", path) from None
    if not data.strip():
        raise UserError("empty file, not a calibration", path)
    if b"\0" in data:
        raise UserError("binary data, not a calibration file", path)
    try:
        return data.decode("utf-8-sig")
    except UnicodeDecodeError:
        raise UserError("binary data (not UTF-8 text), not a calibration file", path) from None


def detect(text: str, path: Path) -> Format:
    """The format of a calibration text, from its content."""
    import importlib

    reg = _fill()
    mods = {n: importlib.import_module(f"{__package__}.{n}") for n in ("kitti", "native", "woodscape")}
    basalt, colmap, kalibr = (reg.get(n) and importlib.import_module(f"{__package__}.{n}")
                              for n in ("basalt", "colmap", "kalibr"))
    kitti, native, woodscape = mods["kitti"], mods["native"], mods["woodscape"]
    head = text.lstrip()
    if head.startswith("<?xml") or head.startswith("<opencv_storage"):
        return reg["opencv-xml"]
    if head.startswith("%YAML") or "!!opencv-matrix" in text:
        return reg["opencv-yaml"]
    if head.startswith("{") or head.startswith("["):
        try:
            data = json.loads(text)
        except json.JSONDecodeError as e:
            raise UserError(f"not valid JSON: {e.msg} at line {e.lineno}", path) from None
        if basalt and basalt.looks_like(data):
            return reg["basalt"]
        if woodscape.looks_like(data):
            return reg["woodscape"]
        raise UserError("JSON that is neither a Basalt calibration (value0) nor a WoodScape one (intrinsic)",
                        path)
    if kitti.looks_like(text) or head.startswith("calib_time"):
        return reg["kitti"]
    if colmap and colmap.looks_like(text):
        return reg["colmap"]
    import yaml

    try:
        data = yaml.safe_load(text)
    except yaml.YAMLError:
        data = None
    if native.looks_like(data):
        return reg["native"]
    if kalibr and kalibr.looks_like(data):
        return reg["kalibr"]
    raise UserError("unrecognised calibration format (expected native YAML, KITTI, WoodScape, OpenCV, "
                    "Kalibr, Basalt or COLMAP); use --format to force one", path)


def format_for_path(path: Path, camera: Camera | None) -> str:
    """Default output format from a file name: *.xml -> opencv-xml, cameras*.txt -> colmap,
    calib_cam_to_cam*.txt -> kitti, camchain*.yaml -> kalibr, *.json -> woodscape for polynomial
    cameras else basalt; anything else native YAML."""
    name = path.name.lower()
    if name.endswith(".xml"):
        return "opencv-xml"
    if name.startswith("cameras") and name.endswith(".txt"):
        return "colmap"
    if name.startswith("calib_cam_to_cam") and name.endswith(".txt"):
        return "kitti"
    if "camchain" in name and name.endswith((".yaml", ".yml")):
        return "kalibr"
    if name.endswith(".json"):
        return "woodscape" if camera is not None and camera.model == "polynomial" else "basalt"
    return "native"
