"""KITTI raw reader: drives (``_sync`` rectified, ``_extract`` raw), timestamps, OXTS speeds, LiDAR, cameras.

A split line names a ``_sync`` frame. Its raw (distorted) image is the ``_extract`` frame whose
``image_xx/timestamps.txt`` entry is nearest to the sync frame's (the two streams are numbered
differently). Cameras come from ``calib_cam_to_cam.txt`` through ``urdn_cli.calib.read_camera``
(camera 02 for ``l``, 03 for ``r``; rectified from ``P_rect_xx`` for the ``_sync`` images); a native
``calib_cam_XX.yaml`` beside it, when present, overrides the raw camera (``urdn synth`` writes one for
lens models KITTI's format cannot hold).
"""

from __future__ import annotations

import functools
from pathlib import Path

import numpy as np

from ..cameras import Camera
from ..errors import UserError
from . import kitti_files as KF
from .paths import FramePaths, _opt
from .splits import SplitLine

CAMERA_OF_SIDE = {"l": "02", "r": "03"}


def camera_id(side: str) -> str:
    try:
        return CAMERA_OF_SIDE[side]
    except KeyError:
        raise UserError(f"KITTI split side must be 'l' or 'r', got {side!r}") from None


def drive_dirs(root: Path, folder: str) -> tuple[Path, Path, Path]:
    """(date folder, ``_sync`` folder, ``_extract`` folder) of a split line's folder."""
    sync = Path(root) / folder
    name = sync.name
    base = name[: -len("_sync")] if name.endswith("_sync") else name
    return sync.parent, sync, sync.parent / f"{base}_extract"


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
    nearest is farther than ``tolerance`` (default: half the median spacing of ``reference``)."""
    reference = np.asarray(reference, dtype=np.float64)
    query = np.asarray(query, dtype=np.float64)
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
    return np.where(np.abs(ref[pick] - query) <= tolerance, idx, -1)


def extract_frame(root: Path, folder: str, cam: str, frame: int) -> int:
    """The ``_extract`` frame index that is the same exposure as sync ``frame`` (nearest timestamp)."""
    _, sync, extract = drive_dirs(root, folder)
    ts = timestamps(sync / f"image_{cam}" / "timestamps.txt")
    if not 0 <= frame < len(ts):
        raise UserError(f"frame {frame} is not in the drive ({len(ts)} timestamps)",
                        sync / f"image_{cam}" / "timestamps.txt")
    te = timestamps(extract / f"image_{cam}" / "timestamps.txt")
    j = int(match_timestamps(ts[frame:frame + 1], te)[0])
    if j < 0:
        raise UserError(f"no extract frame within half a frame of sync frame {frame}",
                        extract / f"image_{cam}" / "timestamps.txt")
    return j


def kitti_paths(root: str | Path, line: SplitLine, raw: bool = True) -> FramePaths:
    root = Path(root)
    cam = camera_id(line.side)
    date_dir, sync, extract = drive_dirs(root, line.folder)
    name = f"{line.frame:010d}"
    if raw:
        j = f"{extract_frame(root, line.folder, cam, line.frame):010d}"
        image = extract / f"image_{cam}" / "data" / f"{j}.png"
        dense = extract / "dense_depth" / f"image_{cam}" / f"{j}.npy"
        dist = extract / "dense_distance" / f"image_{cam}" / f"{j}.npy"
        improved = None
    else:
        image = sync / f"image_{cam}" / "data" / f"{name}.png"
        dense = sync / "dense_depth" / f"image_{cam}" / f"{name}.npy"
        dist = sync / "dense_distance" / f"image_{cam}" / f"{name}.npy"
        improved = _opt(sync / "proj_depth" / "groundtruth" / f"image_{cam}" / f"{name}.png")
    return FramePaths(image=image, velodyne=_opt(sync / "velodyne_points" / "data" / f"{name}.bin"),
                      dense_depth=_opt(dense), dense_distance=_opt(dist), improved_gt=improved,
                      calib_dir=date_dir, camera_id=cam)


def kitti_camera(date_dir: Path, cam: str = "02", raw: bool = True) -> Camera:
    """Camera ``cam`` of a KITTI date folder: raw (brown_conrady, or ``calib_cam_XX.yaml``) or rectified."""
    from ..calib import read_camera

    native = Path(date_dir) / f"calib_cam_{cam}.yaml"
    if raw and native.exists():
        return read_camera(native)
    return read_camera(Path(date_dir) / "calib_cam_to_cam.txt", camera=cam, rectified=not raw)


def read_velodyne(path: str | Path) -> np.ndarray:
    """KITTI ``.bin`` -> float32 (N, 4) x forward, y left, z up, reflectance (LiDAR frame).

    UserError when unreadable or when its byte count is not a multiple of 16 (a truncated scan:
    ``np.fromfile`` alone would drop the trailing bytes silently)."""
    path = Path(path)
    try:
        nbytes = path.stat().st_size
        if nbytes % 16:
            raise UserError(f"not a KITTI velodyne scan ({nbytes} bytes is not a multiple of 16)", path)
        data = np.fromfile(path, dtype=np.float32)
    except OSError as e:
        raise UserError(f"cannot read LiDAR scan: {e.strerror or e.__class__.__name__}", path) from None
    return data.reshape(-1, 4)


@functools.lru_cache(maxsize=64)
def _oxts_cached(folder: str, mtime: float) -> tuple[np.ndarray, np.ndarray]:
    d = Path(folder)
    ts = KF.read_timestamps(d / "timestamps.txt")
    recs = np.stack([KF.read_oxts(d / "data" / f"{i:010d}.txt") for i in range(len(ts))]) if len(ts) else \
        np.zeros((0, 30))
    return ts, recs


def read_drive_oxts(sync_dir: Path) -> tuple[np.ndarray, np.ndarray]:
    """(timestamps (N,) s, records (N, 30)) of a drive's ``oxts`` folder (cached)."""
    d = Path(sync_dir) / "oxts"
    try:
        mtime = (d / "timestamps.txt").stat().st_mtime
    except OSError:
        raise UserError("OXTS timestamps not found", d / "timestamps.txt") from None
    return _oxts_cached(str(d), mtime)


def displacements(sync_dir: Path, frame: int) -> tuple[np.ndarray, float]:
    """Metres travelled t−1→t and t→t+1 (float32 (2,)) from the mean of two OXTS forward speeds (vf,
    field 8) × Δt, and the mean speed over the three frames."""
    ts, rec = read_drive_oxts(sync_dir)
    if not 1 <= frame < len(ts) - 1:
        raise UserError(f"frame {frame} has no OXTS neighbours (drive has {len(ts)} records)", sync_dir / "oxts")
    vf = rec[:, 8]
    d0 = 0.5 * (vf[frame - 1] + vf[frame]) * (ts[frame] - ts[frame - 1])
    d1 = 0.5 * (vf[frame] + vf[frame + 1]) * (ts[frame + 1] - ts[frame])
    return np.array([d0, d1], dtype=np.float32), float(np.mean(np.abs(vf[frame - 1:frame + 2])))
