"""WoodScape calibration JSON, ``radial_poly``, <-> ``polynomial``.

``intrinsic``: ``ρ(θ) = k1θ + k2θ² + k3θ³ + k4θ⁴`` in pixels. The principal point is the image centre
plus ``(cx_offset, cy_offset)``. WoodScape's centre is W/2, H/2, in a frame whose top-left pixel
*corner* is 0. So in urdn's pixel-centre convention ``cx = W/2 − 0.5 + cx_offset`` and
``cy = H/2 − 0.5 + cy_offset``. ``aspect_ratio`` scales v only.

``extrinsic``: ``quaternion`` ``(x, y, z, w)``, scalar last, and ``translation`` of the camera in the
vehicle frame. The vehicle frame is ISO 8855: x forward, y left, z up. So
``T_vehicle_from_cam = [R(q) | t]``, the camera frame being the OpenCV one.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from ..cameras import Camera
from ..errors import UserError
from . import _values as V
from .document import Doc


def looks_like(doc) -> bool:
    data = doc.json()
    return isinstance(data, dict) and "intrinsic" in data


WANTS = "an 'intrinsic' object"
SUFFIXES = ("*.json",)


def read(path: Path, text: str, camera: str | None = None, rectified: bool = False) -> Camera:
    data = Doc(text, path).json()  # one line for invalid or too deeply nested JSON
    intr = V.key(data, "intrinsic", path)
    model = V.key(intr, "model", path, "intrinsic")
    if model != "radial_poly":
        raise UserError(f"intrinsic.model {model!r} is not supported (expected 'radial_poly')", path)
    order = intr.get("poly_order", 4)
    if V.number(order, "intrinsic.poly_order", path) > 4:
        raise UserError(f"intrinsic.poly_order {order} > 4 is not supported", path)
    if camera is not None:
        name = str(data.get("name", ""))
        cam_id = str(camera).strip()
        if cam_id != name and not path.stem.endswith(f"_{cam_id}"):
            raise UserError(f"no camera {cam_id!r} (the file holds camera {name or path.stem!r})", path)

    def num(k: str) -> float:
        return V.number(V.key(intr, k, path, "intrinsic"), f"intrinsic.{k}", path)

    w = V.size(V.key(intr, "width", path, "intrinsic"), "intrinsic.width", path)
    h = V.size(V.key(intr, "height", path, "intrinsic"), "intrinsic.height", path)
    params = {
        "k1": num("k1"), "k2": num("k2"), "k3": num("k3"), "k4": num("k4"),
        "cx": w / 2 - 0.5 + num("cx_offset"),
        "cy": h / 2 - 0.5 + num("cy_offset"),
        "aspect_ratio": num("aspect_ratio"),
    }
    extr = None
    if "extrinsic" in data:
        e = data["extrinsic"]
        q = V.numbers(V.key(e, "quaternion", path, "extrinsic"), "extrinsic.quaternion", path, 4)
        t = V.numbers(V.key(e, "translation", path, "extrinsic"), "extrinsic.translation", path, 3)
        if not 0.9 < float(np.linalg.norm(q)) < 1.1:
            raise UserError(f"extrinsic.quaternion has norm {np.linalg.norm(q):.4g}, not a rotation", path)
        extr = V.extrinsics(V.from_rt(V.quat_to_matrix(q), t), "vehicle")
    name = str(data.get("name", "camera"))
    try:
        return Camera("polynomial", params, w, h, name=name, extrinsics=extr,
                      source={"file": str(path), "format": "woodscape", "camera": name})
    except ValueError as e:
        raise UserError(str(e), path) from None


#: the models this format can hold
HOLDS = ("polynomial",)


def write(camera: Camera) -> str:
    p = camera.params
    T = V.T_ref_from_cam(camera, "vehicle")
    data: dict = {}
    if T is not None:  # a camera with no vehicle extrinsic gets none (never an invented identity)
        data["extrinsic"] = {"quaternion": V.matrix_to_quat(T[:3, :3]).tolist(), "translation": T[:3, 3].tolist()}
    data.update({
        "intrinsic": {
            "aspect_ratio": p["aspect_ratio"],
            "cx_offset": p["cx"] - (camera.width / 2 - 0.5),
            "cy_offset": p["cy"] - (camera.height / 2 - 0.5),
            "height": float(camera.height),
            "k1": p["k1"], "k2": p["k2"], "k3": p["k3"], "k4": p["k4"],
            "model": "radial_poly",
            "poly_order": 4,
            "width": float(camera.width),
        },
        "name": camera.name,
    })
    return json.dumps(data, indent=2) + "\n"
