"""A training run's folder and the names in it, spelled once.

::

    RUN/
      config.toml          the resolved config, with its [resolved] table (train/config.py)
      metrics.jsonl        a record per logged step and validation (train/logging.py)
      checkpoints/
        last.pt            the full checkpoint a run resumes from
        model.pt           the depth network alone: what predict, eval and export take
        epoch_NNN.pt       the weights at each epoch's end (run.keep_epochs of them)
      samples/step_NNNNNN.png   sample pictures
      tb/                  TensorBoard events (with the tensorboard extra)

Paths only: nothing here reads, writes or imports torch.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

LAST = "last.pt"
MODEL = "model.pt"


@dataclass(frozen=True)
class RunFolder:
    """``RunFolder(root)``: the paths of the run folder at ``root`` (see the module docstring)."""

    root: Path

    def __post_init__(self) -> None:
        object.__setattr__(self, "root", Path(self.root))

    @property
    def checkpoints(self) -> Path:
        return self.root / "checkpoints"

    @property
    def last(self) -> Path:
        """``checkpoints/last.pt``: the full checkpoint (optimiser, schedule, RNG) a run resumes from."""
        return self.checkpoints / LAST

    @property
    def model(self) -> Path:
        """``checkpoints/model.pt``: the depth network, camera, size and config, no pose network."""
        return self.checkpoints / MODEL

    def epoch(self, n: int) -> Path:
        """``checkpoints/epoch_NNN.pt``: the light checkpoint written at the end of epoch ``n``."""
        return self.checkpoints / epoch_name(n)

    def epochs(self) -> list[Path]:
        """The epoch checkpoints present, oldest first."""
        return sorted(self.checkpoints.glob("epoch_*.pt"))

    @property
    def metrics(self) -> Path:
        return self.root / "metrics.jsonl"

    @property
    def config(self) -> Path:
        return self.root / "config.toml"

    @property
    def samples(self) -> Path:
        return self.root / "samples"

    def sample(self, step: int) -> Path:
        """``samples/step_NNNNNN.png``: the sample picture of ``step``."""
        return self.samples / f"step_{step:06d}.png"

    @property
    def tb(self) -> Path:
        return self.root / "tb"


def epoch_name(n: int) -> str:
    """``epoch_NNN.pt`` (three digits, zero-padded: they sort by name)."""
    return f"epoch_{n:03d}.pt"
