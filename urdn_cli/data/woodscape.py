"""WoodScape reader: ``rgb_images``, ``previous_images``, ``vehicle_data`` and per-image calibration.

The release holds (previous, current) pairs: frames t−1 and t of id ``k`` are
``previous_images/k_FV_prev.png`` and ``rgb_images/k_FV.png``. Frame t+1 is ``rgb_images/(k+1)_FV.png``
only where id k+1 continues id k (its previous frame's timestamp equals id k's timestamp, as the
consecutive ids of ``urdn synth --layout woodscape`` do); otherwise the sample is a pair.
Displacements come from ``ego_speed`` (km/h) and ``timestamp`` (µs) in ``vehicle_data``: the mean of
two speeds × Δt. A car-body mask is
``masks/<camera>.png`` (non-zero = usable), when present. Synthetic ground truth and LiDAR live in
``synthetic_gt/`` (WoodScape has released neither): ``dense_depth``, ``dense_distance`` (``.npy``) and
``lidar`` (``.bin``, float32 x, y, z, reflectance in the ISO 8855 vehicle frame).
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from ..cameras import Camera
from ..errors import UserError
from .paths import FramePaths, _opt
from .splits import SplitLine


def image_id(frame: int, side: str) -> str:
    return f"{frame:05d}_{side}"


def calibration_path(root: Path, iid: str) -> Path:
    d = Path(root) / "calibration_data" / "calibration"
    native = d / f"{iid}.yaml"
    return native if native.exists() else d / f"{iid}.json"


def woodscape_paths(root: str | Path, line: SplitLine) -> FramePaths:
    root = Path(root)
    iid = image_id(line.frame, line.side)
    gt = root / "synthetic_gt"
    return FramePaths(
        image=root / "rgb_images" / f"{iid}.png", velodyne=_opt(gt / "lidar" / f"{iid}.bin"),
        dense_depth=_opt(gt / "dense_depth" / f"{iid}.npy"),
        dense_distance=_opt(gt / "dense_distance" / f"{iid}.npy"), improved_gt=None,
        calib_dir=calibration_path(root, iid), camera_id=line.side,
    )


def woodscape_camera(path: Path) -> Camera:
    from ..calib import read_camera

    return read_camera(path)


def read_vehicle(path: Path) -> tuple[int, float]:
    """(timestamp in µs, speed in m/s) of a ``vehicle_data`` JSON. UserError names the file."""
    try:
        d = json.loads(Path(path).read_text())
        return int(round(float(d["timestamp"]))), float(d["ego_speed"]) / 3.6
    except FileNotFoundError:
        raise UserError("vehicle data not found", path) from None
    except (OSError, ValueError, KeyError, TypeError) as e:
        raise UserError(f"bad vehicle data ({e.__class__.__name__}: {e})", path) from None


def frame_files(root: Path, line: SplitLine) -> dict[str, Path]:
    """The files a training sample of ``line`` may use (t−1, t, t+1 images and their vehicle data;
    the t+1 ones exist only for consecutive ids)."""
    root = Path(root)
    iid, nid = image_id(line.frame, line.side), image_id(line.frame + 1, line.side)
    return {
        "prev": root / "previous_images" / f"{iid}_prev.png",
        "cur": root / "rgb_images" / f"{iid}.png",
        "next": root / "rgb_images" / f"{nid}.png",
        "v_prev": root / "vehicle_data" / "previous_images" / f"{iid}.json",
        "v_cur": root / "vehicle_data" / "rgb_images" / f"{iid}.json",
        "v_next": root / "vehicle_data" / "rgb_images" / f"{nid}.json",
        "v_next_prev": root / "vehicle_data" / "previous_images" / f"{nid}.json",
        "calib": calibration_path(root, iid),
    }


def next_frame(files: dict[str, Path], odometry: bool) -> bool:
    """Whether id k+1 is frame t+1 of id k: its image exists and (with vehicle data) its previous
    frame's timestamp is id k's, within 100 µs. Without vehicle data consecutive ids cannot be told
    apart from unrelated ones, so every sample is a pair."""
    if not odometry or not files["next"].is_file():
        return False
    if not (files["v_next"].is_file() and files["v_next_prev"].is_file()):
        return False
    tnp, _ = read_vehicle(files["v_next_prev"])
    tc, _ = read_vehicle(files["v_cur"])
    return abs(tnp - tc) <= 100


def displacements(files: dict[str, Path], has_next: bool = True) -> tuple[np.ndarray, float]:
    """Metres t−1→t and t→t+1 (float32 (2,); the second 0 for a pair) and the mean speed (m/s), from
    the mean of two ``ego_speed`` values × Δt."""
    tp, vp = read_vehicle(files["v_prev"])
    tc, vc = read_vehicle(files["v_cur"])
    if not has_next:
        return (np.array([0.5 * (vp + vc) * (tc - tp) * 1e-6, 0.0], dtype=np.float32),
                float(np.mean([vp, vc])))
    tn, vn = read_vehicle(files["v_next"])
    d = np.array([0.5 * (vp + vc) * (tc - tp) * 1e-6, 0.5 * (vc + vn) * (tn - tc) * 1e-6], dtype=np.float32)
    return d, float(np.mean([vp, vc, vn]))


def mask_path(root: Path, side: str) -> Path | None:
    return _opt(Path(root) / "masks" / f"{side}.png")
