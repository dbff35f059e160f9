"""KITTI raw's formats, without its paths: the split side's camera, timestamps, their matching, LiDAR
scans and OXTS speeds.

A split line names a ``_sync`` frame. Its raw (distorted) image is the ``_extract`` exposure whose
timestamp is nearest to the sync frame's (the two streams are numbered differently:
``match_timestamps``). Where each file lives, and the cameras of a date folder, are the KITTI
layout's (``urdn_cli.data.layouts.kitti_raw``).
"""

from __future__ import annotations

import functools
from pathlib import Path

import numpy as np

from ..errors import UserError
from . import kitti_files as KF

CAMERA_OF_SIDE = {"l": "02", "r": "03", "2": "02", "3": "03"}
"""A split line's side -> KITTI camera id (Monodepth2's ``side_map``: l/2 left colour, r/3 right)."""


def camera_id(side: str) -> str:
    try:
        return CAMERA_OF_SIDE[side]
    except KeyError:
        raise UserError(f"KITTI split side must be 'l', 'r', '2' or '3', got {side!r}") from None


@functools.lru_cache(maxsize=256)
def _timestamps_cached(path: str, mtime: float) -> np.ndarray:
    return KF.read_timestamps(path)


def timestamps(path: Path) -> np.ndarray:
    """Seconds (N,) of a ``timestamps.txt`` (cached per file version)."""
    try:
        mtime = path.stat().st_mtime
    except OSError:
        raise UserError("timestamps file not found", path) from None
    return _timestamps_cached(str(path), mtime)


def match_timestamps(query: np.ndarray, reference: np.ndarray, tolerance: float | None = None) -> np.ndarray:
    """Index into ``reference`` (M,) of the nearest time for each ``query`` (N,) time; −1 where the
    nearest is farther than ``tolerance`` (default: half the median spacing of ``reference``). NaN
    entries (blank timestamp lines) match nothing and are never matched."""
    reference = np.asarray(reference, dtype=np.float64)
    query = np.asarray(query, dtype=np.float64)
    if not np.isfinite(reference).all():
        known = np.flatnonzero(np.isfinite(reference))
        if known.size == 0:
            return np.full(query.shape, -1, dtype=np.int64)
        got = match_timestamps(query, reference[known], tolerance)
        return np.where(got >= 0, known[np.maximum(got, 0)], -1)
    order = np.argsort(reference)
    ref = reference[order]
    pos = np.clip(np.searchsorted(ref, query), 1, max(len(ref) - 1, 1))
    left, right = ref[pos - 1], ref[np.minimum(pos, len(ref) - 1)]
    pick = np.where(np.abs(query - left) <= np.abs(right - query), pos - 1, np.minimum(pos, len(ref) - 1))
    if len(ref) == 1:
        pick = np.zeros_like(pick)
    if tolerance is None:
        tolerance = 0.5 * float(np.median(np.diff(ref))) if len(ref) > 1 else np.inf
    idx = order[pick]
    with np.errstate(invalid="ignore"):
        return np.where(np.abs(ref[pick] - query) <= tolerance, idx, -1)


def read_velodyne(path: str | Path) -> np.ndarray:
    """KITTI ``.bin`` -> float32 (N, 4) x forward, y left, z up, reflectance (LiDAR frame).

    UserError when unreadable, not a regular file (a FIFO never blocks), over ``inputs.MAX_SCAN_BYTES``,
    or when its byte count is not a multiple of 16 (a truncated scan: ``np.fromfile`` alone would drop
    the trailing bytes silently)."""
    from ..inputs import MAX_SCAN_BYTES, regular_file

    path = Path(path)
    nbytes = regular_file(path, "velodyne scan", MAX_SCAN_BYTES).st_size
    try:
        if nbytes % 16:
            raise UserError(f"not a KITTI velodyne scan ({nbytes} bytes is not a multiple of 16)", path)
        data = np.fromfile(path, dtype=np.float32)
    except OSError as e:
        raise UserError(f"cannot read LiDAR scan: {e.strerror or e.__class__.__name__}", path) from None
    return data.reshape(-1, 4)


def oxts_displacements(ts: np.ndarray, rec: np.ndarray, frame: int,
                       times: np.ndarray | None = None) -> tuple[np.ndarray, float]:
    """Metres travelled t−1→t and t→t+1 (float32 (2,)) from the mean of two OXTS forward speeds (vf,
    field 8) × Δt, and the mean speed over the three frames; ``ts`` (N,) s and ``rec`` (N, 30) a
    drive's records, ``frame`` in 1..N−2. ``times`` (3,) s: the exposures' own timestamps of frames
    t−1, t, t+1 (the images'), which give Δt when known; else the OXTS timestamps do."""
    vf = rec[:, 8]
    t = np.asarray(ts[frame - 1:frame + 2] if times is None else times, dtype=np.float64)
    d0 = 0.5 * (vf[frame - 1] + vf[frame]) * (t[1] - t[0])
    d1 = 0.5 * (vf[frame] + vf[frame + 1]) * (t[2] - t[1])
    return np.array([d0, d1], dtype=np.float32), float(np.mean(np.abs(vf[frame - 1:frame + 2])))
