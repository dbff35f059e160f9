"""Bounds checked before anything large is allocated: image sides, memory estimates, finite numbers.

``MAX_SIDE`` (16384 px) bounds every image size a command accepts (``--size``, a calibration's own
size, a checkpoint's training size); ``MAX_TABLE_PIXELS`` (4096² px) a ray table's scale 0, baked or
read. ``check_memory(nbytes, what)`` refuses a job whose estimated peak memory exceeds the memory
available now (``MemAvailable`` of ``/proc/meminfo``, else the physical memory), so a huge request
fails in a second with one line instead of swapping for minutes.
"""

from __future__ import annotations

import math
import os
from collections.abc import Sequence

from .errors import UserError

MAX_SIDE = 16384
# a ray table's scale 0 (W·H): 4096² px is 200 MiB of float32 rays; tables are at training size
MAX_TABLE_PIXELS = 1 << 24
BAKE_BYTES_PER_PX = 160  # measured peak of ``lut.bake`` (4 scales, brown_conrady): ~150 B per scale-0 pixel
# per frame in flight (``--threads`` frames render at once): the peak RSS of ``urdn synth`` (kitti, 4 frames)
# grows by 505 B/px from 256x96 to 1024x384 at --threads 1 and by 1200 B/px at --threads 2
SYNTH_BYTES_PER_PX = 720
# one LiDAR sweep in flight per thread: 118 B per ray measured (64 beams x 360/step azimuths, 0.045..0.36 deg)
SYNTH_BYTES_PER_RAY = 160
# a sequence's capture times, poses and noise, held while it renders: 650-750 B per frame measured (2e4..2e5)
SYNTH_BYTES_PER_FRAME = 1024
LIDAR_BEAMS = 64
# the depth network's forward pass without gradients (ResNet-18, 4 scales): 590-720 B per input pixel measured
# from 1280x384 down to 320x96 (batch 2); what predict and export need per image
NET_BYTES_PER_PX = 800


def check_side(size: Sequence[int], what: str = "--size") -> tuple[int, int]:
    """``size`` (W, H) as ints when both are in 1..MAX_SIDE; UserError naming ``what`` otherwise."""
    w, h = int(size[0]), int(size[1])
    if not (0 < w <= MAX_SIDE and 0 < h <= MAX_SIDE):
        raise UserError(f"{what}: {w}x{h} is outside the limit of 1..{MAX_SIDE} px a side")
    return w, h


def parse_size(text: object, what: str = "--size", where: object | None = None,
               error: type[UserError] = UserError, also: str = "") -> tuple[int, int]:
    """The one ``WxH`` parser: ``"608x224"`` -> (608, 224), both in 1..MAX_SIDE. Otherwise ``error``
    (a UserError class) naming ``what`` (and the file ``where``); ``also`` names other accepted
    spellings in the message (e.g. ``" or auto"``)."""
    try:
        w, h = str(text).lower().split("x")
        size = int(w), int(h)
    except ValueError:
        raise error(f"{what} must be WxH (e.g. 608x224){also}, got {text!r}", where) from None
    if size[0] <= 0 or size[1] <= 0:
        raise error(f"{what} must be positive, got {text!r}", where)
    if max(size) > MAX_SIDE:
        raise error(f"{what}: {size[0]}x{size[1]} is outside the limit of 1..{MAX_SIDE} px a side", where)
    return size


def check_table_size(size: Sequence[int], what: str = "ray table") -> tuple[int, int]:
    """``size`` (W, H) of a ray table as ints when both sides are in 1..MAX_SIDE and W·H is at most
    ``MAX_TABLE_PIXELS``; UserError naming ``what`` otherwise (checked before a bake and before a read)."""
    w, h = check_side(size, what)
    if w * h > MAX_TABLE_PIXELS:
        raise UserError(f"{what}: {w}x{h} is {w * h} pixels, over the limit of {MAX_TABLE_PIXELS} (4096x4096)")
    return w, h


def available_memory() -> int | None:
    """Bytes of memory available to a new allocation now (None when unknown): the machine's
    ``MemAvailable`` (else its physical memory), and no more than what this process's address-space
    limit (``RLIMIT_AS``, as ``ulimit -v`` sets it) leaves above its current size."""
    machine = _machine_memory()
    left = address_space_left()
    if left is None:
        return machine
    return left if machine is None else min(machine, left)


def _machine_memory() -> int | None:
    try:
        with open("/proc/meminfo") as f:
            for line in f:
                if line.startswith("MemAvailable:"):
                    return int(line.split()[1]) * 1024
    except (OSError, ValueError, IndexError):
        pass
    try:
        return int(os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES"))
    except (ValueError, OSError, AttributeError):
        return None


def address_space_left() -> int | None:
    """Bytes between this process's virtual size (``VmSize``) and its ``RLIMIT_AS`` soft limit; None
    when there is no limit (or it cannot be read)."""
    try:
        import resource

        soft, _ = resource.getrlimit(resource.RLIMIT_AS)
        if soft == resource.RLIM_INFINITY or soft < 0:
            return None
        with open("/proc/self/status") as f:
            size = next(int(ln.split()[1]) * 1024 for ln in f if ln.startswith("VmSize:"))
    except (ImportError, OSError, ValueError, StopIteration):
        return None
    return max(0, int(soft) - size)


def _gib(n: float) -> str:
    return f"{n / 2**30:.1f} GiB"


def check_memory(nbytes: float, what: str) -> None:
    """UserError when ``nbytes`` (an estimate of a job's peak) exceeds the memory available."""
    avail = available_memory()
    if avail is not None and nbytes > avail:
        raise UserError(f"{what} needs about {_gib(nbytes)} of memory; {_gib(avail)} is available")


def bake_memory(size: Sequence[int]) -> float:
    """Estimated peak bytes of baking a table at ``size`` (W, H)."""
    return float(BAKE_BYTES_PER_PX) * int(size[0]) * int(size[1])


def lidar_rays(step_deg: float | None) -> float:
    """Rays of one synthetic LiDAR sweep at an azimuth step of ``step_deg`` degrees (0 for None)."""
    return 0.0 if step_deg is None else LIDAR_BEAMS * round(360.0 / float(step_deg))


def synth_parts(size: Sequence[int], threads: int = 1, frames: int = 0,
                lidar_step: float | None = None) -> dict[str, float]:
    """The terms of ``synth_memory`` in bytes: ``pixels`` (every thread renders a frame of its own, with its
    own rays, hits and texture temporaries), ``lidar`` (a sweep per thread at ``lidar_step`` degrees) and
    ``frames`` (a sequence's ``frames`` capture records)."""
    t = max(1, int(threads))
    return {"pixels": float(SYNTH_BYTES_PER_PX) * int(size[0]) * int(size[1]) * t,
            "lidar": float(SYNTH_BYTES_PER_RAY) * lidar_rays(lidar_step) * t,
            "frames": float(SYNTH_BYTES_PER_FRAME) * max(0, int(frames))}


def synth_memory(size: Sequence[int], threads: int = 1, frames: int = 0, lidar_step: float | None = None) -> float:
    """Estimated peak bytes of rendering a synthetic dataset at ``size`` (W, H) on ``threads`` threads, with
    ``frames`` a sequence and a LiDAR sweep every ``lidar_step`` degrees (``synth_parts``, summed)."""
    return sum(synth_parts(size, threads, frames, lidar_step).values())


def synth_threads(size: Sequence[int], threads: int, lidar_step: float | None = None) -> int:
    """The most threads, up to ``threads``, whose ``synth_memory`` fits the memory available now (at least 1:
    ``check_memory`` then says whether one frame fits). The output is the same at any thread count."""
    avail = available_memory()
    if avail is None:
        return max(1, int(threads))
    per_thread = synth_memory(size, 1, 0, lidar_step)
    return max(1, min(int(threads), int(avail // per_thread)))


def check_synth_memory(size: Sequence[int], threads: int, frames: int, lidar_step: float | None) -> None:
    """``check_memory`` of ``synth_memory``, naming the term that dominates: the render size, ``--lidar-step``
    (rays a sweep) or ``--frames``; before any folder or worker exists."""
    parts = synth_parts(size, threads, frames, lidar_step)
    top = max(parts, key=parts.get)
    what = {"pixels": f"rendering at {int(size[0])}x{int(size[1])}",
            "lidar": f"--lidar-step {lidar_step:g} ({int(lidar_rays(lidar_step))} rays a sweep)",
            "frames": f"--frames {int(frames)}"}[top]
    check_memory(sum(parts.values()), what)


def net_memory(size: Sequence[int], batch: int = 1) -> float:
    """Estimated peak bytes of one forward pass of the depth network on ``batch`` images of ``size`` (W, H)."""
    return float(NET_BYTES_PER_PX) * int(size[0]) * int(size[1]) * max(1, int(batch))


def finite(value: float, what: str) -> float:
    """``value`` when it is a finite number; UserError naming ``what`` for NaN or infinity."""
    if isinstance(value, bool):
        raise UserError(f"{what} must be a number, got {value!r}")
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise UserError(f"{what} must be a number, got {value!r}") from None
    if not math.isfinite(v):
        raise UserError(f"{what} must be a finite number, got {value!r}")
    return v
