"""KITTI raw text files other than calibration: ``timestamps.txt`` and OXTS ``data/*.txt`` (read and write).

- ``timestamps.txt``: one ``YYYY-MM-DD HH:MM:SS.fffffffff`` per frame (nanoseconds, local time).
- OXTS: one line of 30 space-separated values per frame, in ``OXTS_FIELDS`` order (vf, vl, vu at
  zero-based indices 8, 9, 10). Poses from lat/lon follow the KITTI devkit (Mercator scaled by the
  cosine of the first frame's latitude; EARTH_RADIUS below).
"""

from __future__ import annotations

import datetime as _dt
from pathlib import Path

import numpy as np

from ..errors import UserError
from ..inputs import read_text

OXTS_FIELDS = (
    "lat", "lon", "alt", "roll", "pitch", "yaw", "vn", "ve", "vf", "vl", "vu", "ax", "ay", "az", "af",
    "al", "au", "wx", "wy", "wz", "wf", "wl", "wu", "pos_accuracy", "vel_accuracy", "navstat", "numsats",
    "posmode", "velmode", "orimode",
)
OXTS_INT_FIELDS = ("navstat", "numsats", "posmode", "velmode", "orimode")
EARTH_RADIUS = 6378137.0

OXTS_DATAFORMAT = """lat:   latitude of the oxts-unit (deg)
lon:   longitude of the oxts-unit (deg)
alt:   altitude of the oxts-unit (m)
roll:  roll angle (rad),    0 = level, positive = left side up,      range: -pi   .. +pi
pitch: pitch angle (rad),   0 = level, positive = front down,        range: -pi/2 .. +pi/2
yaw:   heading (rad),       0 = east,  positive = counter clockwise, range: -pi   .. +pi
vn:    velocity towards north (m/s)
ve:    velocity towards east (m/s)
vf:    forward velocity, i.e. parallel to earth-surface (m/s)
vl:    leftward velocity, i.e. parallel to earth-surface (m/s)
vu:    upward velocity, i.e. perpendicular to earth-surface (m/s)
ax:    acceleration in x, i.e. in direction of vehicle front (m/s^2)
ay:    acceleration in y, i.e. in direction of vehicle left (m/s^2)
az:    acceleration in z, i.e. in direction of vehicle top (m/s^2)
af:    forward acceleration (m/s^2)
al:    leftward acceleration (m/s^2)
au:    upward acceleration (m/s^2)
wx:    angular rate around x (rad/s)
wy:    angular rate around y (rad/s)
wz:    angular rate around z (rad/s)
wf:    angular rate around forward axis (rad/s)
wl:    angular rate around leftward axis (rad/s)
wu:    angular rate around upward axis (rad/s)
pos_accuracy:  velocity accuracy (north/east in m)
vel_accuracy:  velocity accuracy (north/east in m/s)
navstat:       navigation status (see navstat_to_string)
numsats:       number of satellites tracked by primary GPS receiver
posmode:       position mode of primary GPS receiver (see gps_mode_to_string)
velmode:       velocity mode of primary GPS receiver (see gps_mode_to_string)
orimode:       orientation mode of primary GPS receiver (see gps_mode_to_string)
"""


def format_timestamp(ns: int) -> str:
    """Nanoseconds since the Unix epoch (UTC, written as local time) -> KITTI's timestamp text."""
    sec, frac = divmod(int(ns), 1_000_000_000)
    t = _dt.datetime(1970, 1, 1) + _dt.timedelta(seconds=sec)
    return f"{t:%Y-%m-%d %H:%M:%S}.{frac:09d}"


def parse_timestamp(text: str) -> int:
    """KITTI timestamp text -> nanoseconds since the epoch (ValueError if malformed)."""
    text = text.strip()
    date, _, frac = text.partition(".")
    t = _dt.datetime.strptime(date, "%Y-%m-%d %H:%M:%S")
    if not frac.isdigit():
        raise ValueError(f"bad fractional seconds in {text!r}")
    sec = (t - _dt.datetime(1970, 1, 1)) // _dt.timedelta(seconds=1)
    return int(sec) * 1_000_000_000 + int(frac.ljust(9, "0")[:9])


def read_timestamps(path: str | Path) -> np.ndarray:
    """``timestamps.txt`` -> seconds since the epoch, float64 (N,), one per line: line i is frame i.

    A blank line (KITTI writes one where a frame's data was lost) keeps its index and is NaN: the
    frame has no timestamp, so it is nobody's neighbour (dropping the line would shift every later
    frame by one). UserError names the file and line of anything else that is not a timestamp."""
    path = Path(path)
    try:
        lines = read_text(path, "timestamps file").splitlines()
    except (OSError, UnicodeDecodeError) as e:
        raise UserError(f"cannot read timestamps: {e.__class__.__name__}", path) from None
    out = np.full(len(lines), np.nan, dtype=np.float64)
    for i, ln in enumerate(lines):
        if not ln.strip():
            continue
        try:
            ns = parse_timestamp(ln)
        except ValueError:
            raise UserError(f"line {i + 1}: not a KITTI timestamp: {ln[:40]!r}", path) from None
        out[i] = ns / 1e9
    return out


def write_timestamps(path: str | Path, ns: list[int]) -> None:
    Path(path).write_text("".join(format_timestamp(t) + "\n" for t in ns))


def format_oxts(values: dict[str, float]) -> str:
    """One OXTS line (30 fields) from a mapping of field name to value (missing fields are 0)."""
    parts = []
    for k in OXTS_FIELDS:
        v = values.get(k, 0)
        parts.append(str(int(v)) if k in OXTS_INT_FIELDS else f"{float(v):.15g}")
    return " ".join(parts)


#: |vf| above this (m/s) is no vehicle's speed: a corrupt record, refused rather than trained on as metres
MAX_SPEED = 1000.0


def read_oxts(path: str | Path) -> np.ndarray:
    """One OXTS ``.txt`` -> float64 (30,). UserError naming the file (and field) for a record that is
    not 30 numbers, holds NaN or infinity (``nan``, ``1e999``) in any field, or a forward speed ``vf``
    over ``MAX_SPEED`` m/s: a displacement made of it would train on NaN, or on nonsense, as metres."""
    path = Path(path)
    try:
        vals = np.array([float(x) for x in read_text(path, "OXTS record").split()], dtype=np.float64)
    except (OSError, UnicodeDecodeError, ValueError) as e:
        raise UserError(f"cannot read OXTS record: {e.__class__.__name__}", path) from None
    if vals.shape != (30,):
        raise UserError(f"OXTS record has {vals.size} values, expected 30", path)
    bad = np.flatnonzero(~np.isfinite(vals))
    if bad.size:
        i = int(bad[0])
        raise UserError(f"OXTS field {OXTS_FIELDS[i]} (value {i + 1} of 30) is {vals[i]}, not a finite number", path)
    vf = vals[OXTS_FIELDS.index("vf")]
    if abs(vf) > MAX_SPEED:
        raise UserError(f"OXTS forward speed vf = {vf:g} m/s is over {MAX_SPEED:g} m/s: not a vehicle's speed", path)
    return vals


def latlon_to_mercator(lat, lon, scale: float) -> tuple[np.ndarray, np.ndarray]:
    """KITTI devkit ``latlonToMercator``: metres (mx, my)."""
    lat, lon = np.asarray(lat, dtype=np.float64), np.asarray(lon, dtype=np.float64)
    mx = scale * lon * np.pi * EARTH_RADIUS / 180
    my = scale * EARTH_RADIUS * np.log(np.tan((90 + lat) * np.pi / 360))
    return mx, my


def mercator_to_latlon(mx, my, scale: float) -> tuple[np.ndarray, np.ndarray]:
    """Inverse of ``latlon_to_mercator``."""
    lon = np.asarray(mx, dtype=np.float64) * 180 / (np.pi * EARTH_RADIUS * scale)
    lat = 360 / np.pi * np.arctan(np.exp(np.asarray(my, dtype=np.float64) / (scale * EARTH_RADIUS))) - 90
    return lat, lon


def oxts_poses(oxts: np.ndarray) -> np.ndarray:
    """KITTI devkit ``convertOxtsToPose``: (N, 30) -> (N, 4, 4) poses of the OXTS unit relative to the
    first frame (x forward, y left, z up at the first frame)."""
    oxts = np.asarray(oxts, dtype=np.float64)
    scale = np.cos(oxts[0, 0] * np.pi / 180)
    mx, my = latlon_to_mercator(oxts[:, 0], oxts[:, 1], scale)
    out = np.zeros((len(oxts), 4, 4))
    T0 = None
    for i, o in enumerate(oxts):
        rx, ry, rz = o[3], o[4], o[5]
        Rx = np.array([[1, 0, 0], [0, np.cos(rx), -np.sin(rx)], [0, np.sin(rx), np.cos(rx)]])
        Ry = np.array([[np.cos(ry), 0, np.sin(ry)], [0, 1, 0], [-np.sin(ry), 0, np.cos(ry)]])
        Rz = np.array([[np.cos(rz), -np.sin(rz), 0], [np.sin(rz), np.cos(rz), 0], [0, 0, 1]])
        T = np.eye(4)
        T[:3, :3] = Rz @ Ry @ Rx
        T[:3, 3] = [mx[i], my[i], o[2]]
        if T0 is None:
            T0 = np.linalg.inv(T)
        out[i] = T0 @ T
    return out
