"""KITTI raw calibration text files: ``calib_cam_to_cam.txt`` and ``calib_velo_to_cam.txt``.

Layout: one ``KEY: values`` per line. ``calib_time`` holds colons, so a line splits at its first colon
only. Some copies wrap a matrix over several lines, so a line without a key continues the last one.

Cameras, with ``xx`` from 00 to 03:

- raw: ``S_xx`` is W H, ``K_xx`` is 3×3 row-major, ``D_xx`` is k1 k2 p1 p2 k3. They read as
  ``brown_conrady``;
- rectified: ``S_rect_xx`` and ``P_rect_xx``, 3×4, read as ``rectilinear`` with P's fx, fy, cx, cy;
- ``R_xx`` and ``T_xx`` map camera-00 coordinates to camera xx: ``x_xx = R·x_00 + T``. They are kept
  as the extrinsic: ``T_cam_from_ref = [R | T]`` and ``T_ref_from_cam`` its inverse, with reference
  ``camera_00``. A rectified camera's extrinsic from unrectified camera 00 is
  ``[I | K⁻¹·P[:, 3]]·[R_rect_00 | 0]``.

KITTI's pixel origin is the centre of the top-left pixel, as urdn's. No shift is made.
"""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np

from ..cameras import Camera
from ..errors import UserError
from . import _values as V
from .document import read_text

CAMERA_IDS = ("00", "01", "02", "03")
_KEY = re.compile(r"^([A-Za-z_][A-Za-z0-9_]*)\s*:(.*)$")
_CAMERA_KEY = re.compile(r"^(S|K|D|R|T|S_rect|R_rect|P_rect)_(\d\d)\s*:", re.M)


def parse(text: str, path: Path | str | None = None) -> dict[str, str]:
    """Every ``KEY: value`` of a KITTI calibration text as raw strings, wrapped lines joined."""
    out: dict[str, str] = {}
    last = None
    for n, raw in enumerate(text.splitlines(), 1):
        line = raw.strip()
        if not line:
            continue
        m = _KEY.match(line)
        if m:
            last = m.group(1)
            if last in out:
                raise UserError(f"line {n}: key {last} appears twice", path)
            out[last] = m.group(2).strip()
        elif last is not None and _is_numeric(line):
            out[last] += " " + line
        else:
            raise UserError(f"line {n}: expected 'KEY: values', got {line[:40]!r}", path)
    if not out:
        raise UserError("no 'KEY: values' lines (empty KITTI calibration)", path)
    return out


def _is_numeric(s: str) -> bool:
    try:
        [float(x) for x in s.split()]
    except ValueError:
        return False
    return True


def read_kitti_calib(path: str | Path) -> dict[str, np.ndarray]:
    """Every numeric key of a KITTI calibration file as a float64 array.

    E.g. ``"K_02"`` is ``(9,)``, ``"P_rect_02"`` ``(12,)`` and ``"S_02"`` ``(2,)``. Non-numeric values such
    as ``calib_time`` are left out. UserError on bad input.
    """
    path = Path(path)
    raw = parse(read_text(path), path)
    out: dict[str, np.ndarray] = {}
    for k, v in raw.items():
        if _is_numeric(v):
            out[k] = V.numbers(v, k, path, text=True)
    return out


def velo_to_cam(path: str | Path) -> np.ndarray:
    """``calib_velo_to_cam.txt`` -> ``T_cam00_from_velo`` ``(4, 4)``, from R, row-major 3×3, and T ``(3,)``."""
    path = Path(path)
    d = parse(read_text(path), path)
    R = V.numbers(V.key(d, "R", path), "R", path, 9, text=True)
    T = V.numbers(V.key(d, "T", path), "T", path, 3, text=True)
    return V.rigid(V.from_rt(R, T), "R/T", path)


def camera_ids(text: str) -> list[str]:
    """Camera ids that a calib_cam_to_cam text mentions, sorted."""
    return sorted({m.group(2) for m in _CAMERA_KEY.finditer(text)})


def looks_like(doc) -> bool:
    """True for a KITTI calibration text: any ``K_xx:`` or ``P_rect_xx:`` line, or ``calib_time:`` first."""
    return bool(_CAMERA_KEY.search(doc.text)) or doc.head.startswith("calib_time")


WANTS = "K_xx / S_xx / P_rect_xx lines"
SUFFIXES = ("calib_cam_to_cam*.txt",)


def read(path: Path, text: str, camera: str | None = None, rectified: bool = False) -> Camera:
    """One camera of a ``calib_cam_to_cam.txt``, by default ``02``."""
    d = parse(text, path)
    if "K_00" not in d and "R" in d and "T" in d:
        raise UserError("this is a LiDAR-to-camera file (calib_velo_to_cam.txt); it holds no camera "
                        "intrinsics: give calib_cam_to_cam.txt", path)
    cid = "02" if camera is None else str(camera).strip()
    if re.fullmatch(r"\d", cid):
        cid = "0" + cid
    have = camera_ids(text)
    if cid not in have:
        raise UserError(f"no camera {cid!r} (the file has {', '.join(have) or 'none'})", path)

    def get(name: str, count: int) -> np.ndarray:
        return V.numbers(V.key(d, name, path), name, path, count, text=True)

    extr = None
    if rectified:
        S = get(f"S_rect_{cid}", 2)
        P = get(f"P_rect_{cid}", 12).reshape(3, 4)
        w, h = V.size(S[0], f"S_rect_{cid}", path), V.size(S[1], f"S_rect_{cid}", path)
        params = {"fx": P[0, 0], "fy": P[1, 1], "cx": P[0, 2], "cy": P[1, 2]}
        model = "rectilinear"
        if "R_rect_00" in d:
            R0 = get("R_rect_00", 9).reshape(3, 3)
            t = np.linalg.solve(P[:, :3], P[:, 3])
            T_cam_from_ref = V.from_rt(np.eye(3), t) @ V.from_rt(R0, np.zeros(3))
            extr = V.extrinsics(V.invert_rigid(T_cam_from_ref), "camera_00", T_cam_from_ref=T_cam_from_ref)
    else:
        S = get(f"S_{cid}", 2)
        K = get(f"K_{cid}", 9).reshape(3, 3)
        D = get(f"D_{cid}", 5)
        w, h = V.size(S[0], f"S_{cid}", path), V.size(S[1], f"S_{cid}", path)
        params = {"fx": K[0, 0], "fy": K[1, 1], "cx": K[0, 2], "cy": K[1, 2],
                  "k1": D[0], "k2": D[1], "p1": D[2], "p2": D[3], "k3": D[4]}
        model = "brown_conrady"
        if f"R_{cid}" in d and f"T_{cid}" in d:
            T = V.from_rt(get(f"R_{cid}", 9), get(f"T_{cid}", 3))
            T_cam_from_ref = V.rigid(T, f"R_{cid}/T_{cid}", path)
            extr = V.extrinsics(V.invert_rigid(T_cam_from_ref), "camera_00", T_cam_from_ref=T_cam_from_ref)
    try:
        return Camera(model, params, w, h, name=f"kitti_{cid}" + ("_rect" if rectified else ""),
                      extrinsics=extr,
                      source={"file": str(path), "format": "kitti", "camera": cid,
                              "rectified": bool(rectified)})
    except ValueError as e:
        raise UserError(str(e), path) from None


def write_cam_to_cam(cams: dict, calib_time: str, corner_dist: float) -> str:
    """A whole ``calib_cam_to_cam.txt`` as KITTI writes it, with ``%e`` numbers.

    ``cams`` maps each id 00..03 to its ``S K D R T S_rect R_rect P_rect`` value lists, row-major.
    """
    lines = [f"calib_time: {calib_time}", f"corner_dist: {corner_dist:e}"]
    for cid in CAMERA_IDS:
        for key in ("S", "K", "D", "R", "T", "S_rect", "R_rect", "P_rect"):
            lines.append(f"{key}_{cid}: {_e(cams[cid][key])}")
    return "\n".join(lines) + "\n"


def write_velo_to_cam(R, T, calib_time: str) -> str:
    """``calib_velo_to_cam.txt`` as KITTI writes it, with zero ``delta_f`` and ``delta_c``.

    ``R`` ``(9,)`` row-major and ``T`` ``(3,)`` give camera 00 from the Velodyne.
    """
    return (f"calib_time: {calib_time}\nR: {_e(R)}\nT: {_e(T)}\n"
            "delta_f: 0.000000e+00 0.000000e+00\ndelta_c: 0.000000e+00 0.000000e+00\n")


def _e(vals) -> str:
    return " ".join(f"{float(v):e}" for v in vals)


def write(camera: Camera) -> str:
    """A ``calib_cam_to_cam.txt`` holding ``camera`` as raw camera xx: its KITTI id, else ``02``.

    ``rectilinear`` is written with zero distortion. It reads back as brown_conrady with D = 0.
    """
    src = camera.source or {}
    cid = str(src.get("camera")) if src.get("format") == "kitti" and src.get("camera") in CAMERA_IDS else "02"
    p = camera.params
    d = {k: p.get(k, 0.0) for k in ("k1", "k2", "p1", "p2", "k3")}
    K = [p["fx"], 0.0, p["cx"], 0.0, p["fy"], p["cy"], 0.0, 0.0, 1.0]
    T = np.eye(4)
    ex = camera.extrinsics or {}
    if ex.get("reference") == "camera_00" and "T_ref_from_cam" in ex:
        T = V.invert_rigid(np.asarray(ex["T_ref_from_cam"]))

    def row(vals) -> str:
        return " ".join(f"{float(v):.17g}" for v in vals)

    lines = [
        "calib_time: 01-Jan-2000 00:00:00",
        "corner_dist: 0.000000e+00",
        f"S_{cid}: {row([camera.width, camera.height])}",
        f"K_{cid}: {row(K)}",
        f"D_{cid}: {row(d.values())}",
        f"R_{cid}: {row(T[:3, :3].ravel())}",
        f"T_{cid}: {row(T[:3, 3])}",
    ]
    return "\n".join(lines) + "\n"


#: the models this format can hold
HOLDS = ("brown_conrady", "rectilinear")


# ---------------------------------------------------------------- LiDAR projections
def kitti_rect_projection(cam2cam: dict[str, np.ndarray], cam_from_velo: np.ndarray,
                          cam: str = "02") -> np.ndarray:
    """``P_velo2im = P_rect_<cam> · R_rect_00 · velo_to_cam`` -> ``(3, 4)`` float64.

    ``cam2cam`` holds the keys of calib_cam_to_cam.txt, such as ``P_rect_02`` ``(12,)`` and ``R_rect_00``
    ``(9,)``. ``cam_from_velo`` is ``(4, 4)``: LiDAR -> unrectified camera 00.
    """
    r_rect = np.eye(4)
    r_rect[:3, :3] = np.asarray(cam2cam["R_rect_00"], np.float64).reshape(3, 3)
    p_rect = np.asarray(cam2cam[f"P_rect_{cam}"], np.float64).reshape(3, 4)
    return p_rect @ r_rect @ np.asarray(cam_from_velo, np.float64)


def kitti_raw_extrinsic(cam2cam: dict[str, np.ndarray], cam_from_velo: np.ndarray,
                        cam: str = "02") -> np.ndarray:
    """``(4, 4)`` LiDAR -> unrectified camera ``cam``: ``[R_cam | T_cam] · velo_to_cam``.

    KITTI's ``R_xx`` and ``T_xx`` map camera-00 coordinates into camera xx: ``X_xx = R_xx·X_00 + T_xx``.
    """
    t = np.eye(4)
    t[:3, :3] = np.asarray(cam2cam[f"R_{cam}"], np.float64).reshape(3, 3)
    t[:3, 3] = np.asarray(cam2cam[f"T_{cam}"], np.float64).reshape(3)
    return t @ np.asarray(cam_from_velo, np.float64)


def rect_image_shape(cam2cam: dict[str, np.ndarray], cam: str = "02") -> tuple[int, int]:
    """``(H, W)`` of the rectified image, from ``S_rect_<cam>``, which is stored as W H."""
    w, h = np.asarray(cam2cam[f"S_rect_{cam}"]).astype(np.int32)[:2]
    return int(h), int(w)
