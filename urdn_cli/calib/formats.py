"""The format registry: detection from content, lookup by name, and which formats can hold a camera.

Each format module declares:

- ``looks_like(doc) -> bool``, on a ``Doc``: the text, parsed lazily as JSON or YAML;
- ``WANTS``: what detection looks for, named in messages;
- ``SUFFIXES``: the file-name patterns that choose it as an output format;
- ``HOLDS``: the models it can hold;
- ``read``, and optionally a writer;
- optionally ``restrict(camera) -> reason | None``, for values a model's file cannot hold. Kalibr's
  radtan, e.g., has no k3.

``Format.can_hold`` is derived from ``holds`` and ``restrict``. The registry, ``_TABLE``, adds each
format's ``syntax`` and detection ``rank``. The syntax is xml, json, text or yaml. Detection tries the
formats of the document's syntax by rank. So a new format is one module and one row.
"""

from __future__ import annotations

import fnmatch
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

from ..cameras import Camera
from ..errors import UserError
from .document import Doc

Reader = Callable[..., Camera]


@dataclass(frozen=True)
class Format:
    """One calibration file format, as the module docstring describes."""

    name: str
    description: str
    read: Reader
    write: Callable[[Camera], str] | None
    holds: tuple[str, ...]
    looks_like: Callable[[Doc], bool]
    wants: str
    suffixes: tuple[str, ...] = ()
    restrict: Callable[[Camera], str | None] | None = None
    #: the reader takes ``size=(W, H)`` (formats that may hold no image size)
    takes_size: bool = False
    #: what the file is written in, which decides the detection pass that tries it: ``xml``,
    #: ``json``, ``text`` (a line format, tried before YAML) or ``yaml`` (a YAML mapping)
    syntax: str = "yaml"
    #: detection tries lower ranks first (then the registry's order)
    rank: int = 0

    def can_hold(self, camera: Camera) -> str | None:
        """None when this format can hold ``camera``, else the reason."""
        if camera.model not in self.holds:
            return f"{self.description} holds {', '.join(self.holds)} cameras, not {camera.model}"
        return self.restrict(camera) if self.restrict is not None else None


#: (format name, module, writer attribute or None, syntax, detection rank, description), in the
#: order messages list them. Detection tries the formats of the document's syntax by rank, then in
#: this order: OpenCV's YAML last (ROS files hold a camera_matrix too), Basalt's JSON before WoodScape's.
_TABLE = (
    ("native", "native", "write", "yaml", 0, "urdn-camera/1 YAML"),
    ("kitti", "kitti", "write", "text", 0, "KITTI raw calib_cam_to_cam.txt"),
    ("woodscape", "woodscape", "write", "json", 1, "WoodScape calibration JSON"),
    ("opencv-yaml", "opencv", "write_yaml", "yaml", 1, "OpenCV FileStorage YAML"),
    ("opencv-xml", "opencv", "write_xml", "xml", 0, "OpenCV FileStorage XML"),
    ("kalibr", "kalibr", "write", "yaml", 0, "Kalibr camchain YAML"),
    ("basalt", "basalt", "write", "json", 0, "Basalt calibration JSON"),
    ("colmap", "colmap", "write", "text", 0, "COLMAP cameras.txt"),
    ("ros", "ros", "write", "yaml", 0, "ROS camera_info YAML"),
    ("camodocal", "camodocal", "write", "yaml", 0, "CamOdoCal / VINS camera YAML"),
    ("orbslam", "orbslam", None, "yaml", 0, "ORB-SLAM3 settings YAML"),
)
FORMATS: dict[str, Format] = {}
_ALIASES = {"opencv": "opencv-yaml", "opencv_yaml": "opencv-yaml", "opencv_xml": "opencv-xml",
            "yaml": "native", "urdn": "native", "camchain": "kalibr", "kitti-raw": "kitti",
            "camera_info": "ros", "ros-camera-info": "ros", "vins": "camodocal", "orb-slam3": "orbslam",
            "orbslam3": "orbslam", "orb_slam3": "orbslam", "openvins": "kalibr"}


def _fill() -> dict[str, Format]:
    """The registry, built on first use: the reader modules import numpy and torch."""
    if not FORMATS:
        from . import basalt, camodocal, colmap, kalibr, kitti, native, opencv, orbslam, ros, woodscape

        modules = {m.__name__.rsplit(".", 1)[1]: m for m in
                   (basalt, camodocal, colmap, kalibr, kitti, native, opencv, orbslam, ros, woodscape)}
        for name, mod, writer, syntax, rank, desc in _TABLE:
            m = modules[mod]
            xml = syntax == "xml"
            FORMATS[name] = Format(name, desc, m.read, getattr(m, writer) if writer else None, tuple(m.HOLDS),
                                   m.looks_like_xml if xml else m.looks_like, m.WANTS_XML if xml else m.WANTS,
                                   tuple(m.SUFFIXES_XML if xml else m.SUFFIXES), getattr(m, "restrict", None),
                                   bool(getattr(m, "TAKES_SIZE", False)), syntax, rank)
    return FORMATS


def _by_syntax(syntax: str) -> list[Format]:
    """The formats written in ``syntax``, in the order detection tries them."""
    return sorted((f for f in _fill().values() if f.syntax == syntax), key=lambda f: f.rank)


def get_format(name: str) -> Format:
    """Format by name or alias; UserError listing the known ones."""
    reg = _fill()
    key = str(name).strip().lower()
    key = _ALIASES.get(key, key)
    if key not in reg:
        raise UserError(f"unknown calibration format {name!r}; known: {', '.join(reg)}")
    return reg[key]


def writable_formats(camera: Camera) -> list[str]:
    """Names of the formats whose writer can hold ``camera`` (native first)."""
    return [f.name for f in _fill().values() if f.write is not None and f.can_hold(camera) is None]


def check_model(fmt: str, model: str) -> None:
    """UserError, before any work, when format ``fmt`` cannot hold a ``model`` camera at all."""
    spec = get_format(fmt)
    if spec.write is None:
        raise UserError(f"urdn reads {spec.description} files but does not write them; formats that can hold a "
                        f"{model} camera: {', '.join(_writers_of(model))}")
    if model not in spec.holds:
        raise UserError(f"--format {spec.name} cannot hold a {model} camera; formats that can: "
                        f"{', '.join(_writers_of(model))}")


def _writers_of(model: str) -> list[str]:
    return [f.name for f in _fill().values() if f.write is not None and model in f.holds]


def detect(text: str, path: Path) -> Format:
    """The format of a calibration text, from its content; UserError saying what it was tried as."""
    return detect_doc(Doc(text, path))


def detect_doc(doc: Doc) -> Format:
    """The first format of the document's syntax, ``Format.syntax``, whose ``looks_like`` accepts it.

    XML comes first, then JSON, else the line formats and then the YAML mappings. UserError naming what
    each lacked.
    """
    path = doc.path
    if doc.kind == "xml":
        return _by_syntax("xml")[0]
    if doc.kind == "json":
        data = doc.json()
        json_formats = _by_syntax("json")
        for f in json_formats:
            if f.looks_like(doc):
                return f
        what = "a JSON object" if isinstance(data, dict) else f"a JSON {type(data).__name__}"
        tried = " and ".join(f"{f.description.split(' calibration')[0]} (wants {f.wants})" for f in json_formats)
        raise UserError(f"{what} that is none of the JSON calibration formats: tried as {tried}", path)
    text_formats = _by_syntax("text")
    for f in text_formats:
        if f.looks_like(doc):
            return f
    data = doc.yaml()
    yaml_formats = _by_syntax("yaml")
    if not isinstance(data, dict):
        kind = "YAML" if data is not None else "empty YAML"
        shown = type(data).__name__ if data is not None else "nothing"
        lines = ", ".join(f.name.upper() for f in text_formats)
        raise UserError(f"{kind} ({shown}, not a mapping) that is none of the calibration formats ({lines}, "
                        "or a YAML mapping: " + ", ".join(f.description for f in yaml_formats) + ")", path)
    for f in yaml_formats:
        if f.looks_like(doc):
            return f
    tried = "; ".join(f"{f.description} (wants {f.wants})" for f in yaml_formats)
    raise UserError(f"a YAML mapping that is none of the calibration formats; tried as {tried}. "
                    "Use --format to force one", path)


def format_for_path(path: Path, camera: Camera | str | None) -> str:
    """The default output format for a file name: the first format whose ``SUFFIXES`` match and that holds the model.

    Patterns are tried longest first. ``camera`` is a Camera or a model name. Native YAML is the answer
    when no pattern matches. With several matches and none holding the model, the first match is given,
    so that ``check_model`` names the problem.
    """
    name = path.name.lower()
    model = camera.model if isinstance(camera, Camera) else camera
    hits: list[tuple[int, Format]] = []
    for f in _fill().values():
        if f.write is None:
            continue
        best = max((len(p) for p in f.suffixes if fnmatch.fnmatchcase(name, p)), default=-1)
        if best >= 0:
            hits.append((best, f))
    if not hits:
        return "native"
    hits.sort(key=lambda t: -t[0])
    if model is not None:
        for _, f in hits:
            if model in f.holds:
                return f.name
    return hits[0][1].name
