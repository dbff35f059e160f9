"""Wall-clock budgets for ``urdn demo``: a deadline on an injectable clock, what each phase spent, and
the sizing rules (frames to render, machine busy or not) as pure functions.

All times are seconds on ``clock`` (``time.monotonic`` unless a test injects another).
"""

from __future__ import annotations

import time
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from dataclasses import dataclass, field

Clock = Callable[[], float]

#: a probe that got less than this share of the cores it asked for ran on a busy machine
BUSY_SHARE = 0.7


@dataclass
class Budget:
    """A deadline and a ledger: ``with budget.phase("training"): ...`` adds the phase's seconds to ``spent``."""

    deadline: float
    clock: Clock = time.monotonic
    spent: dict[str, float] = field(default_factory=dict)

    @classmethod
    def of(cls, seconds: float, clock: Clock = time.monotonic) -> Budget:
        return cls(clock() + seconds, clock)

    def left(self) -> float:
        return self.deadline - self.clock()

    @contextmanager
    def phase(self, name: str) -> Iterator[None]:
        t0 = self.clock()
        try:
            yield
        finally:
            self.spent[name] = self.spent.get(name, 0.0) + self.clock() - t0


def cpu_share(cpu_seconds: float, wall_seconds: float, threads: int = 1) -> float:
    """The share of ``threads`` cores a piece of work got: CPU time over (wall time × threads)."""
    return cpu_seconds / max(wall_seconds * max(threads, 1), 1e-9)


def is_busy(share: float) -> bool:
    """Whether a probe with this ``cpu_share`` ran on a machine busy with other work."""
    return share < BUSY_SHARE


def busy_factor(share: float, most: float = 1.3) -> float:
    """How much longer than on a free core fixed work is budgeted when a probe got ``share`` of its cores:
    1 on a free machine, ``BUSY_SHARE / share`` below it, at most ``most``."""
    return min(most, max(1.0, BUSY_SHARE / max(share, 1e-9)))


def _renders_rectified(layout: str) -> bool:
    from .data.layouts import synthesis

    return synthesis(layout).rectified


def work_per_sequence(layout: str, frames: int) -> tuple[int, int]:
    """(camera renders, LiDAR sweeps) that ``urdn synth`` does for one sequence of ``frames`` frames: the KITTI
    layout renders raw frames 0..N+1 and rectified frames 1..N and sweeps every instant once; the WoodScape
    layout renders one frame more than it writes (the previous image of the first) and sweeps each written.
    ``layout``: a ``urdn synth --layout`` name; one whose ``Synthesis.rectified`` renders as KITTI's."""
    if _renders_rectified(layout):
        return 2 * frames + 2, frames + 2
    return frames + 1, frames


def frames_for_budget(seconds: float, per_render: float, per_sweep: float, layout: str, sequences: int,
                      most: int, least: int = 6, overhead: float = 1.3) -> int:
    """The frames per sequence (``least`` .. ``most``) whose rendering fits in ``seconds``, given the measured
    seconds per render and per LiDAR sweep; ``overhead`` covers writing the files and the probe's optimism
    (on a busy 2-core machine synthesis took 1.3× the probe's estimate)."""
    def cost(n: int) -> float:
        renders, sweeps = work_per_sequence(layout, n)
        return overhead * sequences * (renders * per_render + sweeps * per_sweep)

    n = most
    while n > least and cost(n) > seconds:
        n -= 1
    return n


def probe_seconds(layout: str, renders: int, per_render: float, per_sweep: float, overhead: float = 1.3) -> float:
    """What the first ``renders`` renders of a sequence (no more than its frames) should take by the probe:
    the KITTI layout renders a sequence's rectified frames before any sweep; the WoodScape layout sweeps
    each frame after the first as it renders it."""
    sweeps = 0 if _renders_rectified(layout) else max(renders - 1, 0)
    return overhead * (renders * per_render + sweeps * per_sweep)


def slowdown(elapsed: float, expected: float) -> float:
    """How many times slower than expected a piece of work ran (1: as sized)."""
    return elapsed / max(expected, 1e-9)
