"""OpenCV FileStorage YAML and XML, in the layouts of OpenCV's calibration samples.

Keys come in either spelling:

- ``camera_matrix`` or ``Camera_Matrix``: 3×3;
- ``distortion_coefficients`` or ``Distortion_Coefficients``: 1×N or N×1;
- ``image_width`` or ``image_Width``, and ``image_height`` or ``image_Height``.

``samples/cpp/tutorial_code/calib3d/camera_calibration`` writes the capitalised ones.
``samples/cpp/calibration.cpp`` writes the lower-case ones.

The plain variant has N = 4, 5, 8, 12 or 14 OpenCV coefficients:
``k1 k2 p1 p2 [k3 [k4 k5 k6 [s1..s4 [τx τy]]]]``. It reads as ``brown_conrady``. With k4..k6 not zero
it is the rational model. Then a Brown-Conrady camera is fitted to it by ``rational.py``, with the
residuals in its ``fit``. Thin-prism and tilt terms must be zero. The fisheye variant has
``fisheye_model: 1``, as the samples write it, or ``distortion_model: fisheye``. Its N = 4 are the
k1..k4 of ``cv2.fisheye``, and it reads as ``kannala_brandt``. No distortion, or
``distortion_model: none`` with zeros, reads as ``rectilinear``. OpenCV's pixel origin is urdn's. No
shift is made.

Reading does not go through ``cv2.FileStorage``. That raises ``SystemError`` on truncated input and
accepts DOCTYPEs. YAML goes through ``_yaml.safe_load``. XML goes through ``xml.etree``, with any
DOCTYPE or ENTITY refused before parsing. Writing uses ``cv2.FileStorage``.
"""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np

from ..cameras import Camera
from ..errors import UserError
from . import _values as V
from . import _yaml

_K_KEYS = ("camera_matrix", "Camera_Matrix", "cameraMatrix", "K")
_D_KEYS = ("distortion_coefficients", "Distortion_Coefficients", "dist_coeffs", "distCoeffs", "D")
_W_KEYS = ("image_width", "image_Width")
_H_KEYS = ("image_height", "image_Height")
_FISHEYE = {"fisheye", "equidistant", "kannala_brandt", "opencv_fisheye"}
_NONE = {"none", "pinhole", "rectilinear"}
WANTS = "camera_matrix or Camera_Matrix (an opencv-matrix)"
WANTS_XML = "<opencv_storage>"
SUFFIXES = ()
SUFFIXES_XML = ("*.xml",)


def _is_matrix(v: object) -> bool:
    return isinstance(v, dict) and "data" in v and ("dt" in v or "rows" in v)


def looks_like(doc) -> bool:
    data = doc.mapping()
    return isinstance(data, dict) and any(_is_matrix(data.get(k)) for k in _K_KEYS)


def looks_like_xml(doc) -> bool:
    return doc.kind == "xml"


def parse_xml(text: str, path: Path) -> dict:
    """An ``<opencv_storage>`` document as the mapping the YAML loader gives. UserError on bad XML.

    Matrices become ``{rows, cols, dt, data}``, numbers stay numbers, and everything else is a string.
    """
    import xml.etree.ElementTree as ET

    if re.search(r"<!\s*(DOCTYPE|ENTITY)", text, re.I):
        raise UserError("XML with a DOCTYPE or ENTITY declaration: refused (OpenCV files have none)", path)
    try:
        root = ET.fromstring(text)
    except ET.ParseError as e:
        raise UserError(f"not valid XML: {str(e).splitlines()[0]}", path) from None
    if root.tag != "opencv_storage":
        raise UserError(f"XML whose root is <{root.tag[:40]}>, not <opencv_storage>", path)

    def scalar(t: str | None):
        t = (t or "").strip()
        if _yaml.is_float12(t):
            if re.fullmatch(r"[-+]?[0-9]+", t):
                if len(t.lstrip("+-")) > 4300:  # Python's int-string limit: one line, not a traceback
                    raise UserError("holds an integer of more than 4300 digits", path)
                return int(t)
            return float(t)
        return t.strip('"')

    out: dict = {}
    for el in root:
        if el.get("type_id") in ("opencv-matrix", "opencv-nd-matrix"):
            m = {c.tag: (c.text or "") for c in el}
            data = m.get("data", "").split()
            out[el.tag] = {"rows": scalar(m.get("rows")), "cols": scalar(m.get("cols")),
                           "dt": m.get("dt", "").strip(), "data": [scalar(x) for x in data]}
        elif len(el) == 0:
            out[el.tag] = scalar(el.text)
    return out


def _get(data: dict, names: tuple[str, ...]):
    for n in names:
        if n in data:
            return n, data[n]
    return names[0], None


def _matrix(data: dict, names: tuple[str, ...], path: Path, required: bool) -> tuple[str, np.ndarray | None]:
    name, node = _get(data, names)
    if node is None:
        if required:
            raise UserError(f"missing key {name!r} (or {', '.join(repr(n) for n in names[1:])})", path)
        return name, None
    if isinstance(node, dict):
        vals = V.numbers(V.key(node, "data", path, name), f"{name}.data", path)
        rows, cols = node.get("rows"), node.get("cols")
        if rows is not None and cols is not None:
            r, c = V.size(rows, f"{name}.rows", path), V.size(cols, f"{name}.cols", path)
            if r * c != len(vals):
                raise UserError(f"{name}: rows x cols = {r}x{c} but data has {len(vals)} values", path)
        return name, vals
    return name, V.numbers(node, name, path)


def _scalar(data: dict, names: tuple[str, ...], path: Path):
    name, v = _get(data, names)
    if v is None:
        raise UserError(f"missing key {name!r} (or {', '.join(repr(n) for n in names[1:])})", path)
    return name, v


def read(path: Path, text: str, camera: str | None = None, rectified: bool = False) -> Camera:
    if camera is not None:
        raise UserError(f"no camera {camera!r}: an OpenCV calibration file holds one camera", path)
    head = text.lstrip("\ufeff \t\r\n")
    data = parse_xml(text, path) if head.startswith("<") else _yaml.safe_load(text, path)
    if not isinstance(data, dict):
        raise UserError("not an OpenCV FileStorage mapping", path)
    kname, K = _matrix(data, _K_KEYS, path, required=True)
    if K.size != 9:
        raise UserError(f"{kname}: expected 3x3 = 9 values, got {K.size}", path)
    K = K.reshape(3, 3)
    if abs(K[0, 1]) > 1e-12 or np.any(K[2] != [0, 0, 1]) or K[1, 0] != 0:
        raise UserError(f"{kname}: expected [fx 0 cx; 0 fy cy; 0 0 1] (skew is not supported)", path)
    dname, D = _matrix(data, _D_KEYS, path, required=False)
    D = np.zeros(0) if D is None else D
    wname, wv = _scalar(data, _W_KEYS, path)
    hname, hv = _scalar(data, _H_KEYS, path)
    w, h = V.size(wv, wname, path), V.size(hv, hname, path)
    dm = data.get("distortion_model")
    dm = dm.strip().lower() if isinstance(dm, str) else ""
    fm = data.get("fisheye_model")
    fisheye = dm in _FISHEYE or (isinstance(fm, (int, float)) and not isinstance(fm, bool) and fm != 0)
    f = {"fx": K[0, 0], "fy": K[1, 1], "cx": K[0, 2], "cy": K[1, 2]}
    name = data.get("camera_name")
    name = name if isinstance(name, str) and name else "camera"
    source = {"file": str(path), "format": "opencv", "camera": None}
    if fisheye:
        if len(D) != 4:
            raise UserError(f"{dname}: the fisheye model needs 4 values (k1 k2 k3 k4), got {len(D)}", path)
        model, params = "kannala_brandt", {**f, "k1": D[0], "k2": D[1], "k3": D[2], "k4": D[3]}
    elif len(D) == 0 or (dm in _NONE and not D.any()):
        model, params = "rectilinear", f
    else:
        if len(D) not in (4, 5, 8, 12, 14):
            raise UserError(f"{dname}: expected 4, 5, 8, 12 or 14 values, got {len(D)}", path)
        if np.any(D[8:] != 0):
            raise UserError(f"{dname}: thin-prism or tilt terms (values 9-{len(D)}) are held by no urdn model", path)
        d = np.concatenate([D, np.zeros(8)])[:8]
        if d[5:8].any():
            from .rational import to_brown_conrady

            return to_brown_conrady(f, d, w, h, path, name=name, source=source)
        model, params = "brown_conrady", {**f, "k1": d[0], "k2": d[1], "p1": d[2], "p2": d[3], "k3": d[4]}
    try:
        return Camera(model, params, w, h, name=name, source=source)
    except ValueError as e:
        raise UserError(str(e), path) from None


#: the models this format can hold
HOLDS = ("rectilinear", "brown_conrady", "kannala_brandt")


def _write(camera: Camera, ext: str) -> str:
    import cv2

    try:
        return _write_fs(camera, ext)
    except (cv2.error, SystemError) as e:  # OpenCV 5 raises SystemError where 4 raised cv2.error
        lines = [ln.strip() for ln in str(e).splitlines() if ln.strip()]
        raise UserError(f"OpenCV could not write this camera as FileStorage: {lines[-1] if lines else e}") from None


def _write_fs(camera: Camera, ext: str) -> str:
    import cv2

    p = camera.params
    K = np.array([[p["fx"], 0.0, p["cx"]], [0.0, p["fy"], p["cy"]], [0.0, 0.0, 1.0]])
    fs = cv2.FileStorage(ext, cv2.FILE_STORAGE_WRITE | cv2.FILE_STORAGE_MEMORY)
    fs.write("camera_name", camera.name)
    fs.write("image_width", int(camera.width))
    fs.write("image_height", int(camera.height))
    fs.write("camera_matrix", K)
    if camera.model == "kannala_brandt":
        fs.write("fisheye_model", 1)
        fs.write("distortion_model", "fisheye")
        D = [p["k1"], p["k2"], p["k3"], p["k4"]]
    elif camera.model == "brown_conrady":
        fs.write("fisheye_model", 0)
        fs.write("distortion_model", "plumb_bob")
        D = [p["k1"], p["k2"], p["p1"], p["p2"], p["k3"]]
    else:
        fs.write("fisheye_model", 0)
        fs.write("distortion_model", "none")
        D = [0.0] * 5
    fs.write("distortion_coefficients", np.array([D], dtype=np.float64))
    return fs.releaseAndGetString()


def write_yaml(camera: Camera) -> str:
    return _write(camera, ".yml")


def write_xml(camera: Camera) -> str:
    return _write(camera, ".xml")
