"""COLMAP ``cameras.txt``: one ``CAMERA_ID MODEL WIDTH HEIGHT PARAMS...`` per line, ``#`` comments.

COLMAP puts the centre of the top-left pixel at ``(0.5, 0.5)``. So ``cx_urdn = cx_colmap − 0.5``, and
cy likewise, in this module only. Models:

- SIMPLE_PINHOLE ``f cx cy`` and PINHOLE ``fx fy cx cy`` read as rectilinear;
- SIMPLE_RADIAL ``f cx cy k``, RADIAL ``f cx cy k1 k2`` and OPENCV ``fx fy cx cy k1 k2 p1 p2`` read as
  brown_conrady;
- FULL_OPENCV, ``… k3 k4 k5 k6``, reads as brown_conrady exactly when k4 = k5 = k6 = 0. Else it is
  fitted to the rational model by ``rational.py``. The camera's ``fit`` then holds a residual report;
- OPENCV_FISHEYE ``fx fy cx cy k1..k4``, SIMPLE_RADIAL_FISHEYE ``f cx cy k``, RADIAL_FISHEYE
  ``f cx cy k1 k2`` and THIN_PRISM_FISHEYE read as kannala_brandt. COLMAP's fisheye models are
  ``θ_d = θ(1 + k1θ² + …)``. THIN_PRISM_FISHEYE is ``fx fy cx cy k1 k2 p1 p2 k3 k4 sx1 sy1``, with
  p1 = p2 = sx1 = sy1 = 0;
- FOV, ``fx fy cx cy ω``, is ``r_d = atan(2r·tan(ω/2))/ω``. No urdn model holds it. It is refused
  unless ω = 0, a pinhole.

``--camera`` is the CAMERA_ID. By default it is the first line's.
"""

from __future__ import annotations

import re
from pathlib import Path

from ..cameras import Camera
from ..errors import UserError
from . import _values as V

_NPARAMS = {"SIMPLE_PINHOLE": 3, "PINHOLE": 4, "SIMPLE_RADIAL": 4, "RADIAL": 5, "OPENCV": 8,
            "FULL_OPENCV": 12, "OPENCV_FISHEYE": 8, "SIMPLE_RADIAL_FISHEYE": 4, "RADIAL_FISHEYE": 5,
            "THIN_PRISM_FISHEYE": 12, "FOV": 5}
_SIMPLE = ("SIMPLE_PINHOLE", "SIMPLE_RADIAL", "RADIAL", "SIMPLE_RADIAL_FISHEYE", "RADIAL_FISHEYE")
_LINE = re.compile(r"^\s*\d+\s+[A-Z_]+\s+\d+\s+\d+(\s+\S+)+\s*$")


def looks_like(doc) -> bool:
    lines = [ln for ln in doc.text.splitlines() if ln.strip() and not ln.lstrip().startswith("#")]
    return bool(lines) and all(_LINE.match(ln) for ln in lines)


WANTS = "lines CAMERA_ID MODEL WIDTH HEIGHT PARAMS"
SUFFIXES = ("cameras*.txt",)


def _lines(text: str, path: Path) -> list[tuple[int, list[str]]]:
    out = []
    for n, ln in enumerate(text.splitlines(), 1):
        s = ln.strip()
        if s and not s.startswith("#"):
            out.append((n, s.split()))
    if not out:
        raise UserError("no camera lines (only comments or blank lines)", path)
    return out


def read(path: Path, text: str, camera: str | None = None, rectified: bool = False) -> Camera:
    rows = _lines(text, path)
    ids = [r[1][0] for r in rows]
    if camera is None:
        n, parts = rows[0]
    else:
        want = str(camera).strip()
        match = [r for r in rows if r[1][0] == want]
        if not match:
            raise UserError(f"no camera {want!r} (the file has {', '.join(ids)})", path)
        n, parts = match[0]
    where = f"line {n}"
    if len(parts) < 4:
        raise UserError(f"{where}: expected CAMERA_ID MODEL WIDTH HEIGHT PARAMS...", path)
    cid, cmodel = parts[0], parts[1]
    if cmodel not in _NPARAMS:
        raise UserError(f"{where}: camera model {cmodel!r} is not supported (expected {', '.join(_NPARAMS)})",
                        path)
    w = V.size(parts[2], f"{where} WIDTH", path, text=True)
    h = V.size(parts[3], f"{where} HEIGHT", path, text=True)
    x = V.numbers(" ".join(parts[4:]), f"{where} {cmodel} params", path, _NPARAMS[cmodel], text=True)
    if cmodel in _SIMPLE:
        f = {"fx": x[0], "fy": x[0], "cx": x[1] - 0.5, "cy": x[2] - 0.5}
        rest = x[3:]
    else:
        f = {"fx": x[0], "fy": x[1], "cx": x[2] - 0.5, "cy": x[3] - 0.5}
        rest = x[4:]
    name, source = f"colmap_{cid}", {"file": str(path), "format": "colmap", "camera": cid}
    kb = None
    if cmodel in ("SIMPLE_PINHOLE", "PINHOLE"):
        model, params = "rectilinear", f
    elif cmodel == "FOV":
        if rest[0] != 0:
            raise UserError(f"{where}: COLMAP's FOV model (r_d = atan(2r·tan(ω/2))/ω, ω = {rest[0]:g}) is held by "
                            "no urdn model", path)
        model, params = "rectilinear", f
    elif cmodel == "OPENCV_FISHEYE":
        kb = rest
    elif cmodel == "SIMPLE_RADIAL_FISHEYE":
        kb = [rest[0], 0.0, 0.0, 0.0]
    elif cmodel == "RADIAL_FISHEYE":
        kb = [rest[0], rest[1], 0.0, 0.0]
    elif cmodel == "THIN_PRISM_FISHEYE":
        k1, k2, p1, p2, k3, k4, sx1, sy1 = rest
        if any((p1, p2, sx1, sy1)):
            raise UserError(f"{where}: THIN_PRISM_FISHEYE with tangential or thin-prism terms (p1 p2 sx1 sy1 not "
                            "all 0) is held by no urdn model", path)
        kb = [k1, k2, k3, k4]
    elif cmodel == "FULL_OPENCV":
        from .rational import to_brown_conrady

        # FULL_OPENCV is k1 k2 p1 p2 k3 k4 k5 k6: OpenCV's rational order
        return to_brown_conrady(f, rest, w, h, path, name=name, source=source)
    else:
        d = {"k1": 0.0, "k2": 0.0, "p1": 0.0, "p2": 0.0, "k3": 0.0}
        if cmodel == "SIMPLE_RADIAL":
            d["k1"] = rest[0]
        elif cmodel == "RADIAL":
            d["k1"], d["k2"] = rest
        else:
            d.update(k1=rest[0], k2=rest[1], p1=rest[2], p2=rest[3])
        model, params = "brown_conrady", {**f, **d}
    if kb is not None:
        model, params = "kannala_brandt", {**f, "k1": kb[0], "k2": kb[1], "k3": kb[2], "k4": kb[3]}
    try:
        return Camera(model, params, w, h, name=name, source=source)
    except ValueError as e:
        raise UserError(str(e), path) from None


#: the models this format can hold
HOLDS = ("rectilinear", "brown_conrady", "kannala_brandt")


def write(camera: Camera) -> str:
    p = camera.params
    f = [p["fx"], p["fy"], p["cx"] + 0.5, p["cy"] + 0.5]
    if camera.model == "rectilinear":
        cm, x = "PINHOLE", f
    elif camera.model == "kannala_brandt":
        cm, x = "OPENCV_FISHEYE", f + [p["k1"], p["k2"], p["k3"], p["k4"]]
    elif p["k3"] == 0:
        cm, x = "OPENCV", f + [p["k1"], p["k2"], p["p1"], p["p2"]]
    else:
        cm, x = "FULL_OPENCV", f + [p["k1"], p["k2"], p["p1"], p["p2"], p["k3"], 0.0, 0.0, 0.0]
    head = ("# Camera list with one line of data per camera:\n"
            "#   CAMERA_ID, MODEL, WIDTH, HEIGHT, PARAMS[]\n"
            "# Number of cameras: 1\n")
    return head + f"1 {cm} {camera.width} {camera.height} " + " ".join(repr(float(v)) for v in x) + "\n"
