"""On-disk cache of ground-truth maps, so that a second evaluation skips the LiDAR projection.

One ``.npz`` per (split lines, ground-truth source, camera, calibration) holding every map in sparse
form: ``index`` (ΣM,) int32 flat pixels, ``value`` (ΣM,) float32, ``offsets`` (N+1,) int64,
``shapes`` (N, 2) int32, ``key`` (the sha256 it was stored under). The key hashes everything the maps
depend on: the algorithm version, the source and camera mode, every split line, the content of
every calibration file, and the size and modification time of every scan or depth file.
"""

from __future__ import annotations

import hashlib
import os
from collections.abc import Iterable
from pathlib import Path

import numpy as np

from ..fsutil import atomic_path
from .groundtruth import SparseDepth

CACHE_VERSION = "urdn-gt-cache/1"


class KeyBuilder:
    """Accumulates what the maps depend on; ``hexdigest()`` is the cache key."""

    def __init__(self, *parts: object) -> None:
        self._h = hashlib.sha256(CACHE_VERSION.encode())
        self._seen: set[Path] = set()
        for p in parts:
            self.add(p)

    def add(self, part: object) -> None:
        self._h.update(b"\0" + repr(part).encode())

    def add_file_stat(self, path: Path | None) -> None:
        """A data file, by path, size and modification time (cheap for thousands of scans)."""
        if path is None:
            self.add(None)
            return
        try:
            st = os.stat(path)
            self.add((str(path), st.st_size, st.st_mtime_ns))
        except OSError:
            self.add((str(path), "missing"))

    def add_file_content(self, path: Path) -> None:
        """A small file (calibration), by content; each path hashed once."""
        path = Path(path)
        if path in self._seen:
            return
        self._seen.add(path)
        try:
            self._h.update(hashlib.sha256(path.read_bytes()).digest())
        except OSError:
            self.add((str(path), "unreadable"))

    def hexdigest(self) -> str:
        return self._h.hexdigest()


def cache_path(folder: Path, label: str, key: str) -> Path:
    safe = "".join(c if c.isalnum() or c in "-_" else "_" for c in label)
    return Path(folder) / f"gt_{safe}_{key[:16]}.npz"


def save(path: Path, key: str, maps: Iterable[SparseDepth]) -> Path:
    """Write the maps atomically."""
    maps = list(maps)
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    offsets = np.zeros(len(maps) + 1, np.int64)
    offsets[1:] = np.cumsum([m.index.size for m in maps])
    index = np.concatenate([m.index for m in maps]).astype(np.int32) if maps else np.zeros(0, np.int32)
    value = np.concatenate([m.value for m in maps]).astype(np.float32) if maps else np.zeros(0, np.float32)
    shapes = np.array([m.shape for m in maps], np.int32).reshape(-1, 2)
    with atomic_path(path) as tmp, open(tmp, "wb") as f:
        np.savez(f, key=np.array(key), index=index, value=value, offsets=offsets, shapes=shapes)
    return path


def _consistent(index: np.ndarray, value: np.ndarray, offsets: np.ndarray, shapes: np.ndarray) -> bool:
    """The arrays describe N sparse maps: offsets rise from 0 to ΣM, every index inside its map."""
    if (index.ndim != 1 or value.shape != index.shape or offsets.ndim != 1 or shapes.ndim != 2
            or shapes.shape[1] != 2 or offsets.size != shapes.shape[0] + 1):
        return False
    if offsets.size and (offsets[0] != 0 or offsets[-1] != index.size or (np.diff(offsets) < 0).any()):
        return False
    if (shapes <= 0).any():
        return False
    for i in range(shapes.shape[0]):
        seg = index[int(offsets[i]):int(offsets[i + 1])]
        if seg.size and (seg.min() < 0 or seg.max() >= int(shapes[i][0]) * int(shapes[i][1])):
            return False
    return bool(np.isfinite(value).all())


def load(path: Path, key: str) -> list[SparseDepth] | None:
    """The cached maps, or None when the file is absent, unreadable or stored under another key."""
    path = Path(path)
    if not path.is_file():
        return None
    from ..inputs import MAX_ARRAY_BYTES, check_npz

    try:
        check_npz(path, "ground-truth cache", MAX_ARRAY_BYTES)  # a forged size is a miss, never inflated
        with np.load(path, allow_pickle=False) as z:
            if str(z["key"]) != key:
                return None
            index, value, offsets, shapes = z["index"], z["value"], z["offsets"], z["shapes"]
    except Exception:  # noqa: BLE001 - a truncated or garbage cache is a miss (rebuilt and rewritten), never fatal
        return None
    if not _consistent(index, value, offsets, shapes):
        return None
    out = []
    for i in range(len(shapes)):
        a, b = int(offsets[i]), int(offsets[i + 1])
        out.append(SparseDepth((int(shapes[i][0]), int(shapes[i][1])), index[a:b].astype(np.int64), value[a:b]))
    return out
