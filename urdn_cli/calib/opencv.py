"""OpenCV FileStorage YAML and XML (the layout of OpenCV's calibration sample).

Keys: ``camera_matrix`` (3×3), ``distortion_coefficients`` (1×N or N×1), ``image_width``,
``image_height``. Plain variant: N = 4, 5, 8, 12 or 14 OpenCV coefficients (k1 k2 p1 p2 [k3 [k4 k5 k6
[s1..s4 [τx τy]]]]) -> ``brown_conrady`` (the terms past k3 must be zero: urdn has no rational model).
Fisheye variant (``fisheye_model: 1`` as OpenCV's sample writes it, or ``distortion_model: fisheye``):
N = 4 (k1..k4 of ``cv2.fisheye``) -> ``kannala_brandt``. No distortion, or ``distortion_model: none``
with zeros -> ``rectilinear``. OpenCV's pixel origin is urdn's: no shift.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ..cameras import Camera
from ..errors import UserError
from . import _values as V

_K_KEYS = ("camera_matrix", "cameraMatrix", "K")
_D_KEYS = ("distortion_coefficients", "dist_coeffs", "distCoeffs", "D")
_FISHEYE = {"fisheye", "equidistant", "kannala_brandt", "opencv_fisheye"}
_NONE = {"none", "pinhole", "rectilinear"}


def _open(text: str, path: Path):
    import cv2

    try:
        fs = cv2.FileStorage(text, cv2.FILE_STORAGE_READ | cv2.FILE_STORAGE_MEMORY)
    except cv2.error as e:
        raise UserError(f"not a valid OpenCV FileStorage file: {_cv_msg(e)}", path) from None
    if not fs.isOpened():
        raise UserError("not a valid OpenCV FileStorage file", path)
    return fs


def _cv_msg(e: Exception) -> str:
    lines = [ln.strip() for ln in str(e).splitlines() if ln.strip()]
    return lines[-1] if lines else e.__class__.__name__


def _node(fs, names: tuple[str, ...]):
    for n in names:
        node = fs.getNode(n)
        if not node.empty():
            return n, node
    return names[0], None


def _matrix(fs, names: tuple[str, ...], path: Path, required: bool) -> tuple[str, np.ndarray | None]:
    import cv2

    name, node = _node(fs, names)
    if node is None:
        if required:
            raise UserError(f"missing key {name!r}", path)
        return name, None
    try:
        m = node.mat() if node.isMap() else None
    except cv2.error as e:
        raise UserError(f"{name}: {_cv_msg(e)} (wrong number of values?)", path) from None
    if m is None:
        if node.isSeq():
            m = np.array([node.at(i).real() if node.at(i).isReal() or node.at(i).isInt() else np.nan
                          for i in range(node.size())])
        else:
            raise UserError(f"{name}: expected an opencv-matrix", path)
    return name, np.asarray(m, dtype=np.float64)


def _scalar(fs, name: str, path: Path) -> float:
    node = fs.getNode(name)
    if node.empty():
        raise UserError(f"missing key {name!r}", path)
    if not (node.isInt() or node.isReal()):
        raise UserError(f"{name}: expected a number, got {node.string()!r}", path)
    return node.real()


def read(path: Path, text: str, camera: str | None = None, rectified: bool = False) -> Camera:
    if camera is not None:
        raise UserError(f"no camera {camera!r}: an OpenCV calibration file holds one camera", path)
    fs = _open(text, path)
    kname, K = _matrix(fs, _K_KEYS, path, required=True)
    if K.size != 9:
        raise UserError(f"{kname}: expected 3x3 = 9 values, got {K.size}", path)
    K = V.numbers(K.ravel(), kname, path, 9).reshape(3, 3)
    if abs(K[0, 1]) > 1e-12 or np.any(K[2] != [0, 0, 1]) or K[1, 0] != 0:
        raise UserError(f"{kname}: expected [fx 0 cx; 0 fy cy; 0 0 1] (skew is not supported)", path)
    dname, D = _matrix(fs, _D_KEYS, path, required=False)
    D = np.zeros(0) if D is None else V.numbers(D.ravel(), dname, path)
    w = V.size(_scalar(fs, "image_width", path), "image_width", path)
    h = V.size(_scalar(fs, "image_height", path), "image_height", path)
    dm_node = fs.getNode("distortion_model")
    dm = dm_node.string().strip().lower() if not dm_node.empty() and dm_node.isString() else ""
    fm = fs.getNode("fisheye_model")
    fisheye = dm in _FISHEYE or (not fm.empty() and (fm.isInt() or fm.isReal()) and fm.real() != 0)
    f = {"fx": K[0, 0], "fy": K[1, 1], "cx": K[0, 2], "cy": K[1, 2]}
    if fisheye:
        if len(D) != 4:
            raise UserError(f"{dname}: the fisheye model needs 4 values (k1 k2 k3 k4), got {len(D)}", path)
        model, params = "kannala_brandt", {**f, "k1": D[0], "k2": D[1], "k3": D[2], "k4": D[3]}
    elif len(D) == 0 or (dm in _NONE and not D.any()):
        model, params = "rectilinear", f
    else:
        if len(D) not in (4, 5, 8, 12, 14):
            raise UserError(f"{dname}: expected 4, 5, 8, 12 or 14 values, got {len(D)}", path)
        if np.any(D[5:] != 0):
            raise UserError(f"{dname}: rational, thin-prism or tilt terms (values 6-{len(D)}) are not "
                            "supported; only k1 k2 p1 p2 k3", path)
        d = np.concatenate([D, np.zeros(5)])[:5]
        model, params = "brown_conrady", {**f, "k1": d[0], "k2": d[1], "p1": d[2], "p2": d[3], "k3": d[4]}
    name_node = fs.getNode("camera_name")
    name = name_node.string() if not name_node.empty() and name_node.isString() else "camera"
    fs.release()
    try:
        return Camera(model, params, w, h, name=name,
                      source={"file": str(path), "format": "opencv", "camera": None})
    except ValueError as e:
        raise UserError(str(e), path) from None


#: the models this format can hold (values may restrict further: see ``can_hold``)
HOLDS = ("rectilinear", "brown_conrady", "kannala_brandt")


def can_hold(camera: Camera) -> str | None:
    if camera.model not in ("rectilinear", "brown_conrady", "kannala_brandt"):
        return f"OpenCV files hold rectilinear, brown_conrady or kannala_brandt cameras, not {camera.model}"
    return None


def _write(camera: Camera, ext: str) -> str:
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
