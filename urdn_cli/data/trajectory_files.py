"""Trajectory files: KITTI odometry ``poses/NN.txt`` and TUM, read and written.

Poses are camera-to-world ``(N, 4, 4)`` float64, metres. KITTI: 12 numbers a line, the row-major 3×4
``P_i``. TUM: ``timestamp tx ty tz qx qy qz qw`` a line (seconds, metres, the Hamilton quaternion of
``P_i``'s rotation). The KITTI odometry layout writes and reads ``poses/NN.txt`` here; ``urdn predict
--poses`` writes both, ``urdn eval --task pose`` reads either.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from ..calib._values import matrix_to_quat, quat_to_matrix
from ..errors import UserError


def homogeneous(poses: np.ndarray) -> np.ndarray:
    """``(N, 3, 4)`` or ``(N, 12)`` or ``(N, 4, 4)`` -> ``(N, 4, 4)`` float64."""
    p = np.asarray(poses, dtype=np.float64)
    if p.ndim == 2 and p.shape[1] == 12:
        p = p.reshape(-1, 3, 4)
    if p.ndim == 3 and p.shape[1:] == (4, 4):
        return p.copy()
    if p.ndim != 3 or p.shape[1:] != (3, 4):
        raise ValueError(f"poses must be (N, 3, 4), (N, 12) or (N, 4, 4), got {p.shape}")
    out = np.zeros((len(p), 4, 4))
    out[:, :3] = p
    out[:, 3, 3] = 1.0
    return out


def kitti_poses_text(poses: np.ndarray) -> str:
    """KITTI odometry ``poses/NN.txt``: the row-major 3×4 of each camera-to-world pose, ``%e`` numbers."""
    return "".join(" ".join(f"{v:e}" for v in P[:3].reshape(-1)) + "\n" for P in homogeneous(poses))


def tum_text(poses: np.ndarray, times: np.ndarray) -> str:
    """TUM trajectory: ``timestamp tx ty tz qx qy qz qw`` per pose (seconds, metres)."""
    P = homogeneous(poses)
    if len(times) != len(P):
        raise ValueError(f"{len(times)} timestamps for {len(P)} poses")
    lines = []
    for t, M in zip(times, P, strict=True):
        q = matrix_to_quat(M[:3, :3])
        lines.append(" ".join(f"{v:.9f}" for v in (float(t), *M[:3, 3], *q)))
    return "# timestamp tx ty tz qx qy qz qw\n" + "\n".join(lines) + "\n"


def read_trajectory(path: str | Path) -> tuple[np.ndarray, np.ndarray | None]:
    """A KITTI (12 numbers a line) or TUM (8) trajectory file -> (camera-to-world ``(N, 4, 4)``,
    timestamps ``(N,)`` s or None). UserError naming the file and line when it is neither."""
    from ..inputs import read_text_or_fail

    path = Path(path)
    text = read_text_or_fail(path, "trajectory file")
    rows, width = [], None
    for n, line in enumerate(text.splitlines(), 1):
        s = line.strip()
        if not s or s.startswith("#"):
            continue
        try:
            vals = [float(v) for v in s.split()]
        except ValueError:
            raise UserError(f"line {n}: not numbers", path) from None
        if len(vals) not in (8, 12) or (width is not None and len(vals) != width):
            raise UserError(f"line {n}: expected 12 numbers (KITTI) or 8 (TUM) on every line, got {len(vals)}",
                            path)
        if not all(math.isfinite(v) for v in vals):
            raise UserError(f"line {n}: a number is not finite", path)
        width = len(vals)
        rows.append(vals)
    if not rows:
        raise UserError("trajectory file holds no pose", path)
    a = np.array(rows)
    if width == 12:
        return homogeneous(a), None
    P = np.zeros((len(a), 4, 4))
    for i, r in enumerate(a):
        if not 0.5 < np.linalg.norm(r[4:8]) < 2.0:
            raise UserError(f"pose {i + 1}: the quaternion is not a unit quaternion", path)
        P[i, :3, :3] = quat_to_matrix(r[4:8])
        P[i, :3, 3] = r[1:4]
        P[i, 3, 3] = 1.0
    return P, a[:, 0]
