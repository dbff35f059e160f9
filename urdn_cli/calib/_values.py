"""Checks shared by the format readers: numbers, counts, keys, rigid transforms.

Every helper raises ``UserError(message, path)`` naming the file and the problem, so a reader never
lets a KeyError, a NaN or a ragged list through to the ``Camera``.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from ..errors import UserError


def _shown(x: Any) -> str:
    """A short repr for messages. A huge value never reaches the one-line error whole."""
    r = repr(x) if not isinstance(x, (list, dict, tuple)) else f"a {type(x).__name__}"
    return r if len(r) <= 40 else r[:37] + "..."


def numbers(
    value: Any, what: str, path: Path | str | None, count: int | Sequence[int] | None = None,
    text: bool = False,
) -> np.ndarray:
    """``value`` as finite float64 ``(n,)``.

    ``value`` is a list of numbers or a number. With ``text`` it is a whitespace-separated string, as the
    text formats hold them. It is strict: a boolean is refused. So is a string where a structured file,
    YAML or JSON, should hold a number, as in ``fx: '88.2'``. ``count`` is the required length, or the
    allowed lengths.
    """
    if isinstance(value, str) and text:
        parts: list = value.split()
    elif isinstance(value, (list, tuple, np.ndarray)):
        parts = list(np.asarray(value, dtype=object).ravel()) if not isinstance(value, np.ndarray) else \
            list(value.ravel())
    else:
        parts = [value]
    out = []
    for x in parts:
        if isinstance(x, (bool, np.bool_)) or (isinstance(x, str) and not text):
            kind = "a boolean" if isinstance(x, (bool, np.bool_)) else "a string"
            raise UserError(f"{what}: expected numbers, got {kind} {_shown(x)}", path)
        try:
            out.append(float(x))
        except (TypeError, ValueError):
            raise UserError(f"{what}: expected numbers, got {_shown(x)}", path) from None
    arr = np.asarray(out, dtype=np.float64)
    if count is not None:
        allowed = (count,) if isinstance(count, int) else tuple(count)
        if len(arr) not in allowed:
            want = " or ".join(str(c) for c in allowed)
            raise UserError(f"{what}: expected {want} values, got {len(arr)}", path)
    bad = ~np.isfinite(arr)
    if bad.any():
        raise UserError(f"{what}: value {int(np.argmax(bad)) + 1} is {arr[bad][0]} (must be finite)", path)
    return arr


def number(value: Any, what: str, path: Path | str | None, text: bool = False) -> float:
    """One finite float."""
    return float(numbers(value, what, path, 1, text=text)[0])


def size(value: Any, what: str, path: Path | str | None, text: bool = False) -> int:
    """A positive integer image dimension of at most ``limits.MAX_SIDE`` px. ``966.0`` is accepted.

    A declared size is bounded here, when the file is parsed, before anything is allocated for it.
    """
    from ..limits import MAX_SIDE

    x = number(value, what, path, text=text)
    if x <= 0 or not float(x).is_integer():
        raise UserError(f"{what}: must be a positive whole number of pixels, got {x:g}", path)
    if x > MAX_SIDE:
        shown = f"{int(x)}" if x < 1e15 else f"{x:g}"
        raise UserError(f"{what}: {shown} px is outside the limit of 1..{MAX_SIDE} px a side", path)
    return int(x)


def key(mapping: Mapping, name: str, path: Path | str | None, where: str = "") -> Any:
    """``mapping[name]`` or UserError ``missing key``."""
    if not isinstance(mapping, Mapping):
        raise UserError(f"{where or 'file'}: expected a mapping, got {type(mapping).__name__}", path)
    if name not in mapping:
        at = f" in {where}" if where else ""
        raise UserError(f"missing key {name!r}{at}", path)
    return mapping[name]


def rigid(T: np.ndarray, what: str, path: Path | str | None) -> np.ndarray:
    """Check a 4×4 rigid transform: an orthonormal rotation to 1e-4, and a last row ``0 0 0 1``."""
    T = np.asarray(T, dtype=np.float64)
    if T.shape != (4, 4):
        raise UserError(f"{what}: expected a 4x4 matrix, got shape {T.shape}", path)
    R = T[:3, :3]
    if not np.allclose(R @ R.T, np.eye(3), atol=1e-4) or np.linalg.det(R) <= 0:
        raise UserError(f"{what}: the rotation is not orthonormal", path)
    if not np.allclose(T[3], [0, 0, 0, 1]):
        raise UserError(f"{what}: last row must be 0 0 0 1", path)
    return T


def invert_rigid(T: np.ndarray) -> np.ndarray:
    """The inverse of a 4×4 transform: the exact matrix inverse.

    Published rotations are rounded, so their transpose is only approximately their inverse.
    """
    out = np.linalg.inv(np.asarray(T, dtype=np.float64))
    out[3] = [0.0, 0.0, 0.0, 1.0]
    return out


def from_rt(R: np.ndarray, t: np.ndarray) -> np.ndarray:
    """4×4 from a rotation ``(9,)`` or ``(3, 3)`` and a translation ``(3,)``."""
    T = np.eye(4)
    T[:3, :3] = np.asarray(R, dtype=np.float64).reshape(3, 3)
    T[:3, 3] = np.asarray(t, dtype=np.float64).reshape(3)
    return T


def quat_to_matrix(q_xyzw: Sequence[float]) -> np.ndarray:
    """Unit quaternion ``(x, y, z, w)``, scalar last, Hamilton -> rotation ``(3, 3)``. Normalises the input."""
    q = np.asarray([float(v) for v in q_xyzw], dtype=np.float64)
    n = float(np.linalg.norm(q))
    if n == 0 or not math.isfinite(n):
        raise ValueError("quaternion has zero or non-finite norm")
    from scipy.spatial.transform import Rotation

    return Rotation.from_quat(q / n).as_matrix()


def matrix_to_quat(R: np.ndarray) -> np.ndarray:
    """Rotation ``(3, 3)`` -> unit quaternion ``(x, y, z, w)`` with w >= 0."""
    from scipy.spatial.transform import Rotation

    q = Rotation.from_matrix(np.asarray(R, dtype=np.float64).reshape(3, 3)).as_quat()
    return q if q[3] >= 0 else -q


def extrinsics(T_ref_from_cam: np.ndarray, reference: str, **extra: Any) -> dict:
    """The ``Camera.extrinsics`` mapping: ``{"T_ref_from_cam": 4×4 list, "reference": name, ...}``."""
    d = {"T_ref_from_cam": np.asarray(T_ref_from_cam, dtype=np.float64).tolist(), "reference": reference}
    for k, v in extra.items():
        d[k] = np.asarray(v, dtype=np.float64).tolist() if isinstance(v, np.ndarray) else v
    return d


def T_ref_from_cam(camera, reference: str | None = None) -> np.ndarray | None:
    """The camera's 4×4 ``T_ref_from_cam``. None when it has none, or another reference."""
    ex = camera.extrinsics
    if not ex or "T_ref_from_cam" not in ex:
        return None
    if reference is not None and ex.get("reference") != reference:
        return None
    return np.asarray(ex["T_ref_from_cam"], dtype=np.float64)
