"""Where a run's numbers go: ``metrics.jsonl`` (always) and TensorBoard (when ``tensorboard`` is
installed: ``pip install 'urdn[tensorboard]'``; ``tensorboard --logdir RUN_DIR/tb``).

TensorBoard gets, at each logged step: ``train/<term>`` for every loss term of the record
(``terms.TERMS``: ``loss``, ``photo``, ``photo_bwd``, ``smooth``, ``consist``), ``train/lr``, ``train/img_per_s``,
``train/data_wait`` and the skip counters; ``val/<metric>`` and ``val_best_constant/<metric>`` for
every validation metric; and images ``samples/input`` (frame t), ``samples/depth`` (1/D, magma, 1st
to 99th percentile) and ``samples/reconstruction`` (frame t from t−1) whenever a sample PNG is
written. A resumed run discards the events after its checkpoint's step (``purge_step``), as
``metrics.jsonl`` is truncated there.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from ..strictjson import dumps
from .run_folder import RunFolder
from .terms import TERMS

TRAIN_SCALARS = (*TERMS, "lr", "img_per_s", "data_wait", "skipped_steps", "empty_steps", "nonfinite_steps")


def tensorboard_available() -> bool:
    """True when ``torch.utils.tensorboard`` imports (the ``tensorboard`` package is installed)."""
    try:
        import torch.utils.tensorboard  # noqa: F401
    except ImportError:
        return False
    return True


def scalars(record: dict) -> dict[str, float]:
    """The TensorBoard scalars of one metrics.jsonl record -> {tag: value} (finite numbers only)."""
    out: dict[str, float] = {}
    for k in TRAIN_SCALARS:
        v = record.get(k)
        if isinstance(v, int | float) and not isinstance(v, bool) and math.isfinite(v):
            out[f"train/{k}"] = float(v)
    val = record.get("val")
    if isinstance(val, dict):
        for group, prefix in (("metrics", "val"), ("best_constant", "val_best_constant")):
            for k, v in (val.get(group) or {}).items():
                if isinstance(v, int | float) and not isinstance(v, bool) and math.isfinite(v):
                    out[f"{prefix}/{k}"] = float(v)
    return out


def depth_colour(depth: np.ndarray) -> np.ndarray:
    """Metres ``(H, W)`` -> RGB ``(3, H, W)`` float in [0, 1]: 1/D through magma, 1st to 99th percentile."""
    import matplotlib

    inv = 1.0 / np.maximum(np.asarray(depth, dtype=np.float64), 1e-3)
    lo, hi = np.percentile(inv, 1), np.percentile(inv, 99)
    t = np.clip((inv - lo) / max(hi - lo, 1e-12), 0, 1)
    return matplotlib.colormaps["magma"](t)[..., :3].transpose(2, 0, 1).astype(np.float32)


class RunLog:
    """``RunLog(run_dir, main, tensorboard=True, purge_step=None)``: ``write(record)`` appends to
    ``metrics.jsonl`` and sends the record's scalars to TensorBoard; ``images(step, image, depth,
    recon)`` sends the sample images. Non-main ranks write nothing."""

    def __init__(self, run_dir: str | Path, main: bool = True, tensorboard: bool = True,
                 purge_step: int | None = None):
        folder = RunFolder(run_dir)
        self.path = folder.metrics
        self.main = main
        self.tb = None
        if main and tensorboard and tensorboard_available():
            from torch.utils.tensorboard import SummaryWriter

            self.tb = SummaryWriter(str(folder.tb), purge_step=purge_step)

    def write(self, record: dict) -> None:
        if not self.main:
            return
        with open(self.path, "a") as f:
            f.write(dumps(record) + "\n")
            f.flush()
        if self.tb is not None and "step" in record:
            for tag, v in scalars(record).items():
                self.tb.add_scalar(tag, v, int(record["step"]))
            self.tb.flush()

    def images(self, step: int, image, depth, recon) -> None:
        """image/recon ``(3, H, W)`` in [0, 1], depth ``(1, H, W)`` metres (tensors or arrays)."""
        if self.tb is None:
            return

        def np_(x):
            return x.detach().float().cpu().numpy() if hasattr(x, "detach") else np.asarray(x, dtype=np.float32)

        self.tb.add_image("samples/input", np.clip(np_(image), 0, 1), step)
        self.tb.add_image("samples/depth", depth_colour(np_(depth)[0]), step)
        self.tb.add_image("samples/reconstruction", np.clip(np_(recon), 0, 1), step)
        self.tb.flush()

    def close(self) -> None:
        if self.tb is not None:
            self.tb.close()
            self.tb = None
