"""Kalibr camchain YAML: ``camchain-*.yaml``, and OpenVINS' ``kalibr_imucam_chain.yaml``.

OpenVINS' file has a ``%YAML:1.0`` first line. Both hold ``camN`` blocks with ``camera_model``,
``distortion_model``, ``intrinsics``, ``distortion_coeffs`` and ``resolution`` ``[W, H]``.

Intrinsics orders are Kalibr's, converted here: pinhole ``[fu fv pu pv]``; omni ``[xi fu fv pu pv]``,
with the paper's ξ; eucm ``[alpha beta fu fv pu pv]``; ds ``[xi alpha fu fv pu pv]``.

Distortion:

- pinhole+radtan ``[k1 k2 r1 r2]`` reads as ``brown_conrady`` with k3 = 0;
- pinhole+equidistant ``[k1 k2 k3 k4]`` reads as ``kannala_brandt``;
- pinhole+none reads as ``rectilinear``;
- omni+radtan reads as ``mei``, and omni+none as ``ucm``;
- eucm and ds take none.

Extrinsics: Kalibr's ``T_cam_imu`` is the camera from the IMU. OpenVINS' ``T_imu_cam`` is the camera
in the IMU frame. Either is kept as ``T_ref_from_cam`` with reference ``imu``. ``T_cn_cnm1`` is camera
n from camera n−1, kept with reference ``camN-1``. Kalibr's pixel origin is urdn's.
"""

from __future__ import annotations

import re
from pathlib import Path

from ..cameras import Camera
from ..errors import UserError
from . import _values as V
from . import _yaml

_CAM = re.compile(r"^cam\d+$")
_INTRINSICS = {"pinhole": ("fx", "fy", "cx", "cy"), "omni": ("xi", "fx", "fy", "cx", "cy"),
               "eucm": ("alpha", "beta", "fx", "fy", "cx", "cy"), "ds": ("xi", "alpha", "fx", "fy", "cx", "cy")}


def _is_camchain(data: object) -> bool:
    return isinstance(data, dict) and any(
        _CAM.match(str(k)) and isinstance(v, dict) and "camera_model" in v for k, v in data.items())


def looks_like(doc) -> bool:
    return _is_camchain(doc.mapping())


WANTS = "camN blocks with camera_model"
SUFFIXES = ("*camchain*.yaml", "*camchain*.yml", "*imucam_chain*.yaml")


def read(path: Path, text: str, camera: str | None = None, rectified: bool = False) -> Camera:
    data = _yaml.safe_load(text, path)
    if not _is_camchain(data):
        raise UserError("not a Kalibr camchain (no camN block with camera_model)", path)
    cams = sorted((k for k in data if _CAM.match(str(k))), key=lambda k: int(k[3:]))
    cid = "cam0" if camera is None else str(camera).strip()
    if cid.isdigit():
        cid = f"cam{int(cid)}"
    if cid not in data:
        raise UserError(f"no camera {cid!r} (the file has {', '.join(cams)})", path)
    c = data[cid]
    where = cid

    def get(k):
        return V.key(c, k, path, where)

    cm = str(get("camera_model")).strip().lower()
    if cm not in _INTRINSICS:
        raise UserError(f"{cid}.camera_model {cm!r} is not supported (expected {', '.join(_INTRINSICS)})", path)
    names = _INTRINSICS[cm]
    vals = dict(zip(names, V.numbers(get("intrinsics"), f"{cid}.intrinsics", path, len(names)), strict=True))
    dm = str(c.get("distortion_model", "none")).strip().lower()
    dc = V.numbers(c.get("distortion_coeffs") or [], f"{cid}.distortion_coeffs", path)
    res = V.numbers(get("resolution"), f"{cid}.resolution", path, 2)
    w, h = V.size(res[0], f"{cid}.resolution", path), V.size(res[1], f"{cid}.resolution", path)
    f = {k: vals[k] for k in ("fx", "fy", "cx", "cy")}
    if cm == "pinhole":
        if dm == "radtan":
            dc = V.numbers(dc, f"{cid}.distortion_coeffs", path, 4)
            model, params = "brown_conrady", {**f, "k1": dc[0], "k2": dc[1], "p1": dc[2], "p2": dc[3], "k3": 0.0}
        elif dm == "equidistant":
            dc = V.numbers(dc, f"{cid}.distortion_coeffs", path, 4)
            model, params = "kannala_brandt", {**f, "k1": dc[0], "k2": dc[1], "k3": dc[2], "k4": dc[3]}
        elif dm == "none":
            model, params = "rectilinear", f
        else:
            raise UserError(f"{cid}: pinhole + {dm} is not supported (radtan, equidistant or none)", path)
    elif cm == "omni" and dm == "radtan":
        dc = V.numbers(dc, f"{cid}.distortion_coeffs", path, 4)
        model, params = "mei", {**f, "xi": vals["xi"], "k1": dc[0], "k2": dc[1], "p1": dc[2], "p2": dc[3]}
    else:
        if dm != "none" and dc.any():
            extra = "; omni takes radtan" if cm == "omni" else ""
            raise UserError(f"{cid}: {cm} + {dm} distortion is not supported (only distortion_model none{extra})",
                            path)
        model = {"omni": "ucm", "eucm": "eucm", "ds": "double_sphere"}[cm]
        params = {**f, **{k: vals[k] for k in names if k not in f}}
    extr = None
    for key, ref in (("T_cam_imu", "imu"), ("T_imu_cam", "imu"), ("T_cn_cnm1", f"cam{int(cid[3:]) - 1}")):
        if key in c:
            T = V.numbers(c[key], f"{cid}.{key}", path, 16).reshape(4, 4)
            T = V.rigid(T, f"{cid}.{key}", path)
            if key == "T_imu_cam":  # the camera in the IMU frame: already T_ref_from_cam
                extr = V.extrinsics(T, ref, **{"T_cam_from_ref": V.invert_rigid(T)})
            else:
                extr = V.extrinsics(V.invert_rigid(T), ref, **{"T_cam_from_ref": T})
            break
    try:
        return Camera(model, params, w, h, name=cid, extrinsics=extr,
                      source={"file": str(path), "format": "kalibr", "camera": cid})
    except ValueError as e:
        raise UserError(str(e), path) from None


#: the models this format can hold (values may restrict further: see ``restrict``)
HOLDS = ("rectilinear", "brown_conrady", "kannala_brandt", "ucm", "eucm", "double_sphere", "mei")


def restrict(camera: Camera) -> str | None:
    if camera.model == "brown_conrady" and camera.params["k3"] != 0:
        return "Kalibr's radtan has no k3 (this camera's k3 is not zero)"
    return None


def write(camera: Camera) -> str:
    import yaml

    p = camera.params
    f = [p["fx"], p["fy"], p["cx"], p["cy"]]
    cm, dm, intr, dc = {
        "rectilinear": ("pinhole", "none", f, []),
        "brown_conrady": ("pinhole", "radtan", f, [p.get("k1"), p.get("k2"), p.get("p1"), p.get("p2")]),
        "kannala_brandt": ("pinhole", "equidistant", f, [p.get("k1"), p.get("k2"), p.get("k3"), p.get("k4")]),
        "ucm": ("omni", "none", [p.get("xi")] + f, []),
        "eucm": ("eucm", "none", [p.get("alpha"), p.get("beta")] + f, []),
        "double_sphere": ("ds", "none", [p.get("xi"), p.get("alpha")] + f, []),
        "mei": ("omni", "radtan", [p.get("xi")] + f, [p.get("k1"), p.get("k2"), p.get("p1"), p.get("p2")]),
    }[camera.model]
    block: dict = {"camera_model": cm, "distortion_coeffs": [float(x) for x in dc], "distortion_model": dm,
                   "intrinsics": [float(x) for x in intr], "resolution": [camera.width, camera.height]}
    T = V.T_ref_from_cam(camera, "imu")
    if T is not None:
        block["T_cam_imu"] = V.invert_rigid(T).tolist()
    block["rostopic"] = f"/{camera.name}/image_raw"
    return yaml.safe_dump({"cam0": block}, sort_keys=False, default_flow_style=None)
