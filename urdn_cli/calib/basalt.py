"""Basalt calibration JSON: ``value0.intrinsics[i]``, ``value0.resolution[i]`` and ``value0.T_imu_cam[i]``.

Camera types:

- ``ds``: fx fy cx cy xi alpha, as in the paper;
- ``eucm``: fx fy cx cy alpha beta;
- ``kb4``: fx fy cx cy k1..k4;
- ``pinhole``: fx fy cx cy;
- ``ucm``, in Basalt's α form: ``r = sin θ / (α + (1 − α) cos θ)`` with f_basalt. So ``ξ = α/(1 − α)``
  and ``f = f_basalt/(1 − α)``. The inverse is ``α = ξ/(1 + ξ)`` and ``f_basalt = f/(1 + ξ)``.

``T_imu_cam`` is ``px py pz qx qy qz qw``: the camera in the IMU frame. It becomes ``T_ref_from_cam``
with reference ``imu``. The writer leaves it out for a camera without an IMU extrinsic. It never
invents an identity. ``--camera`` is the index, 0 by default.
"""

from __future__ import annotations

import json
from pathlib import Path

from ..cameras import Camera
from ..errors import UserError
from . import _values as V
from .document import Doc

_TYPES = {
    "ds": ("double_sphere", ("fx", "fy", "cx", "cy", "xi", "alpha")),
    "eucm": ("eucm", ("fx", "fy", "cx", "cy", "alpha", "beta")),
    "kb4": ("kannala_brandt", ("fx", "fy", "cx", "cy", "k1", "k2", "k3", "k4")),
    "pinhole": ("rectilinear", ("fx", "fy", "cx", "cy")),
    "ucm": ("ucm", ("fx", "fy", "cx", "cy", "alpha")),
}
_BACK = {model: t for t, (model, _) in _TYPES.items()}


def looks_like(doc) -> bool:
    data = doc.json()
    return isinstance(data, dict) and isinstance(data.get("value0"), dict) and "intrinsics" in data["value0"]


WANTS = "value0.intrinsics"
SUFFIXES = ("*.json",)


def read(path: Path, text: str, camera: str | None = None, rectified: bool = False) -> Camera:
    data = Doc(text, path).json()  # one line for invalid or too deeply nested JSON
    v0 = V.key(data, "value0", path)
    intr = V.key(v0, "intrinsics", path, "value0")
    if not isinstance(intr, list) or not intr:
        raise UserError("value0.intrinsics: expected a non-empty list of cameras", path)
    try:
        i = 0 if camera is None else int(str(camera).strip().removeprefix("cam"))
    except ValueError:
        raise UserError(f"--camera must be a camera index 0..{len(intr) - 1}, got {camera!r}", path) from None
    if not 0 <= i < len(intr):
        raise UserError(f"no camera {camera!r} (the file has cameras 0..{len(intr) - 1})", path)
    where = f"value0.intrinsics[{i}]"
    ctype = str(V.key(intr[i], "camera_type", path, where))
    if ctype not in _TYPES:
        raise UserError(f"{where}.camera_type {ctype!r} is not supported (expected {', '.join(_TYPES)})", path)
    model, names = _TYPES[ctype]
    raw = V.key(intr[i], "intrinsics", path, where)
    vals = {k: V.number(V.key(raw, k, path, f"{where}.intrinsics"), f"{where}.intrinsics.{k}", path)
            for k in names}
    if ctype == "ucm":
        a = vals.pop("alpha")
        if not 0 <= a < 1:
            raise UserError(f"{where}.intrinsics.alpha must be in [0, 1) for ucm, got {a}", path)
        for k in ("fx", "fy"):
            vals[k] /= 1 - a
        vals["xi"] = a / (1 - a)
    res = V.key(v0, "resolution", path, "value0")
    if not isinstance(res, list) or len(res) <= i:
        raise UserError(f"value0.resolution: no entry for camera {i}", path)
    wh = V.numbers(res[i], f"value0.resolution[{i}]", path, 2)
    w, h = V.size(wh[0], f"value0.resolution[{i}]", path), V.size(wh[1], f"value0.resolution[{i}]", path)
    extr = None
    tl = v0.get("T_imu_cam")
    if isinstance(tl, list) and len(tl) > i:
        t = tl[i]
        w_ = f"value0.T_imu_cam[{i}]"
        pq = [V.number(V.key(t, k, path, w_), f"{w_}.{k}", path) for k in ("px", "py", "pz", "qx", "qy", "qz", "qw")]
        extr = V.extrinsics(V.from_rt(V.quat_to_matrix(pq[3:]), pq[:3]), "imu")
    try:
        return Camera(model, vals, w, h, name=f"cam{i}", extrinsics=extr,
                      source={"file": str(path), "format": "basalt", "camera": str(i)})
    except ValueError as e:
        raise UserError(str(e), path) from None


#: the models this format can hold
HOLDS = tuple(_BACK)


def write(camera: Camera) -> str:
    ctype = _BACK[camera.model]
    p = dict(camera.params)
    if ctype == "ucm":
        xi = p.pop("xi")
        a = xi / (1 + xi)
        p = {"fx": p["fx"] / (1 + xi), "fy": p["fy"] / (1 + xi), "cx": p["cx"], "cy": p["cy"], "alpha": a}
    names = _TYPES[ctype][1]
    T = V.T_ref_from_cam(camera, "imu")
    v0: dict = {}
    if T is not None:  # a camera with no IMU extrinsic gets none (never an invented identity)
        q = V.matrix_to_quat(T[:3, :3])
        v0["T_imu_cam"] = [{"px": T[0, 3], "py": T[1, 3], "pz": T[2, 3],
                            "qx": q[0], "qy": q[1], "qz": q[2], "qw": q[3]}]
    data = {"value0": {
        **v0,
        "intrinsics": [{"camera_type": ctype, "intrinsics": {k: float(p[k]) for k in names}}],
        "resolution": [[camera.width, camera.height]],
        "calib_accel_bias": [0.0] * 9,
        "calib_gyro_bias": [0.0] * 12,
        "imu_update_rate": 200.0,
        "accel_noise_std": 0.0,
        "gyro_noise_std": 0.0,
        "accel_bias_std": 0.0,
        "gyro_bias_std": 0.0,
        "cam_time_offset_ns": 0,
    }}
    return json.dumps(data, indent=4, default=float) + "\n"
