"""ROS ``camera_info`` YAML: ``camera_calibration_parsers``, ``camera_info_manager``, ``ost.yaml``.

Layout: ``image_width``, ``image_height``, ``camera_name``, ``camera_matrix`` ``{rows: 3, cols: 3, data}``,
``distortion_model``, ``distortion_coefficients`` ``{rows: 1, cols: N, data}``,
``rectification_matrix`` and ``projection_matrix``, 3×4. Models:

- ``plumb_bob``, ``k1 k2 t1 t2 k3``, reads as ``brown_conrady``. All zeros still read as
  brown_conrady, as written;
- ``equidistant``, the k1..k4 of ``cv2.fisheye``, reads as ``kannala_brandt``;
- ``rational_polynomial``, ``k1 k2 t1 t2 k3 k4 k5 k6``, reads as ``brown_conrady`` exactly when
  k4 = k5 = k6 = 0. Else one is fitted to it by ``rational.py``, with the residuals in the camera's ``fit``.

The rectified ``projection_matrix`` is not read. It describes the rectified image, not this camera.
ROS's pixel origin, in ``sensor_msgs/CameraInfo``, is the centre of the top-left pixel, as urdn's.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ..cameras import Camera
from ..errors import UserError
from . import _values as V
from . import _yaml

WANTS = "camera_matrix, distortion_model and distortion_coefficients ({rows, cols, data})"
SUFFIXES = ("*camera_info*.yaml", "ost.yaml")
HOLDS = ("rectilinear", "brown_conrady", "kannala_brandt")
_MODELS = ("plumb_bob", "equidistant", "rational_polynomial")


def looks_like(doc) -> bool:
    data = doc.mapping()
    if not isinstance(data, dict) or "distortion_model" not in data:
        return False
    K = data.get("camera_matrix")
    return isinstance(K, dict) and "data" in K and "dt" not in K  # "dt": an OpenCV FileStorage matrix


def _data(m: dict, name: str, path: Path, count: int | tuple[int, ...] | None = None) -> np.ndarray:
    node = V.key(m, name, path)
    if isinstance(node, dict):
        return V.numbers(V.key(node, "data", path, name), f"{name}.data", path, count)
    return V.numbers(node, name, path, count)


def read(path: Path, text: str, camera: str | None = None, rectified: bool = False) -> Camera:
    data = _yaml.load_mapping(text, path, "a ROS camera_info")
    name = data.get("camera_name")
    name = name if isinstance(name, str) and name else "camera"
    if camera is not None and str(camera) != name:
        raise UserError(f"no camera {camera!r} (the file holds camera {name!r})", path)
    K = _data(data, "camera_matrix", path, 9).reshape(3, 3)
    if K[0, 1] != 0 or K[1, 0] != 0 or np.any(K[2] != [0, 0, 1]):
        raise UserError("camera_matrix: expected [fx 0 cx; 0 fy cy; 0 0 1] (skew is not supported)", path)
    w = V.size(V.key(data, "image_width", path), "image_width", path)
    h = V.size(V.key(data, "image_height", path), "image_height", path)
    dm = V.key(data, "distortion_model", path)
    if not isinstance(dm, str) or dm.strip() not in _MODELS:
        raise UserError(f"distortion_model {dm!r} is not one of {', '.join(_MODELS)}", path)
    dm = dm.strip()
    f = {"fx": K[0, 0], "fy": K[1, 1], "cx": K[0, 2], "cy": K[1, 2]}
    source = {"file": str(path), "format": "ros", "camera": name}
    if dm == "equidistant":
        D = _data(data, "distortion_coefficients", path, 4)
        model, params = "kannala_brandt", {**f, "k1": D[0], "k2": D[1], "k3": D[2], "k4": D[3]}
    elif dm == "plumb_bob":
        D = _data(data, "distortion_coefficients", path, 5)
        model, params = "brown_conrady", {**f, "k1": D[0], "k2": D[1], "p1": D[2], "p2": D[3], "k3": D[4]}
    else:
        D = _data(data, "distortion_coefficients", path, 8)
        from .rational import to_brown_conrady

        return to_brown_conrady(f, D, w, h, path, name=name, source=source)
    try:
        return Camera(model, params, w, h, name=name, source=source)
    except ValueError as e:
        raise UserError(str(e), path) from None


def write(camera: Camera) -> str:
    """camera_info_manager's layout: plumb_bob for rectilinear and brown_conrady, equidistant for KB."""
    p = camera.params
    K = [p["fx"], 0.0, p["cx"], 0.0, p["fy"], p["cy"], 0.0, 0.0, 1.0]
    P = [p["fx"], 0.0, p["cx"], 0.0, 0.0, p["fy"], p["cy"], 0.0, 0.0, 0.0, 1.0, 0.0]
    if camera.model == "kannala_brandt":
        dm, D = "equidistant", [p["k1"], p["k2"], p["k3"], p["k4"]]
    else:
        dm, D = "plumb_bob", [p.get(k, 0.0) for k in ("k1", "k2", "p1", "p2", "k3")]

    def mat(rows: int, cols: int, vals) -> str:
        return f"  rows: {rows}\n  cols: {cols}\n  data: [{', '.join(repr(float(v)) for v in vals)}]\n"

    return (f"image_width: {camera.width}\nimage_height: {camera.height}\ncamera_name: {camera.name}\n"
            f"camera_matrix:\n{mat(3, 3, K)}distortion_model: {dm}\n"
            f"distortion_coefficients:\n{mat(1, len(D), D)}"
            f"rectification_matrix:\n{mat(3, 3, [1, 0, 0, 0, 1, 0, 0, 0, 1])}"
            f"projection_matrix:\n{mat(3, 4, P)}")
