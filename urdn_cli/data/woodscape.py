"""WoodScape's formats, without its paths: per-image calibration, ``vehicle_data`` odometry, pairs.

The release holds (previous, current) pairs: frames t−1 and t of id ``k``. Frame t+1 is id k+1's
image only where id k+1 continues id k (its previous frame's timestamp equals id k's, as the
consecutive ids of ``urdn synth --layout woodscape`` do); otherwise the sample is a pair.
Displacements come from ``ego_speed`` (km/h) and ``timestamp`` (µs) in ``vehicle_data``: the mean of
two speeds × Δt. The files of a sample (``frame_files``: keys ``prev``, ``cur``, ``next``, ``v_prev``,
``v_cur``, ``v_next``, ``v_next_prev``, ``calib``) and every other path are the WoodScape layout's
(``urdn_cli.data.layouts.woodscape``).
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from ..cameras import Camera
from ..errors import UserError
from ..inputs import read_text


def woodscape_camera(path: Path) -> Camera:
    from ..calib import read_camera

    return read_camera(path)


#: ``ego_speed`` (km/h) whose magnitude is above this is no vehicle's speed: refused, not trained on
MAX_SPEED_KMH = 3600.0


def read_vehicle(path: Path) -> tuple[int, float]:
    """(timestamp in µs, speed in m/s) of a ``vehicle_data`` JSON. UserError names the file: missing,
    not JSON, a field missing, or a timestamp or ``ego_speed`` that is NaN, infinite (JSON's ``NaN``,
    ``Infinity``, ``1e999``) or, for the speed, over ``MAX_SPEED_KMH``."""
    import math

    try:
        d = json.loads(read_text(path, "vehicle data file"))
        stamp, speed = float(d["timestamp"]), float(d["ego_speed"])
    except FileNotFoundError:
        raise UserError("vehicle data not found", path) from None
    except (OSError, ValueError, KeyError, TypeError, OverflowError) as e:
        from ..numeric import int_limit

        why = int_limit(e) or f"{e.__class__.__name__}: {e}"
        raise UserError(f"bad vehicle data ({why})", path) from None
    for name, v in (("timestamp", stamp), ("ego_speed", speed)):
        if not math.isfinite(v):
            raise UserError(f"bad vehicle data: {name} is {d[name]!r}, not a finite number", path)
    if abs(speed) > MAX_SPEED_KMH:
        raise UserError(f"bad vehicle data: ego_speed {speed:g} km/h is over {MAX_SPEED_KMH:g} km/h", path)
    return int(round(stamp)), speed / 3.6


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

