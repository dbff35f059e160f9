"""``SparseDepth``: a ground-truth depth map stored as its non-zero pixels (a KITTI scan fills ~5 % of
an image)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class SparseDepth:
    """A depth map stored as its non-zero pixels.

    ``shape`` (H, W); ``index`` (M,) int64 flat indices ``v·W + u``, unique and sorted;
    ``value`` (M,) float32 metres (> 0).
    """

    shape: tuple[int, int]
    index: np.ndarray
    value: np.ndarray

    def dense(self) -> np.ndarray:
        """(H, W) float32, 0 where there is no value."""
        out = np.zeros(self.shape[0] * self.shape[1], np.float32)
        out[self.index] = self.value
        return out.reshape(self.shape)

    @property
    def rows(self) -> np.ndarray:
        """(M,) int64 row of every value."""
        return self.index // self.shape[1]

    @property
    def cols(self) -> np.ndarray:
        """(M,) int64 column of every value."""
        return self.index % self.shape[1]

    @classmethod
    def from_dense(cls, depth: np.ndarray) -> SparseDepth:
        """From an (H, W) map; non-finite and non-positive values mean "no value"."""
        depth = np.asarray(depth)
        if depth.ndim != 2:
            raise ValueError(f"a depth map must be (H, W), got shape {depth.shape}")
        flat = depth.reshape(-1)
        good = np.isfinite(flat) & (flat > 0)
        index = np.flatnonzero(good)
        return cls((int(depth.shape[0]), int(depth.shape[1])), index.astype(np.int64),
                   flat[index].astype(np.float32))
