"""Baking: solve the unit ray of every pixel centre of every scale of a training camera.

At scale s the camera is ``train.scaled(W/2^s, H/2^s)``, by the pixel-centre rule of docs/design.md,
Conventions. Its pixel centres are unprojected once, in float64, by the model's solver. That is the
code ``Camera.unproject`` runs for training, ground truth and calibration. The rays are stored as
float32, by ``Camera.stored_rays``. The round trip is measured on what is stored. The float32 rays
are widened to float64, projected back and compared with the pixel centres. Scales are solved coarse
to fine. A model that ``uses_guess``, such as brown_conrady, starts each scale from the bilinearly
upsampled coarser table. That start is within a few hundredths of a pixel. So one float64 Newton step
replaces a full solve.

A pixel is valid when the model unprojects it and its stored ray projects back inside the model's
domain. Every valid pixel's round trip enters ``roundtrip_max_px``.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence

import numpy as np

from .. import __version__
from ..cameras import Camera
from .table import Lut, training_camera


def scale_sizes(size: Sequence[int], scales: int) -> list[tuple[int, int]]:
    """``[(W, H), (W/2, H/2), ...]`` for ``scales`` scales, by integer division."""
    w, h = int(size[0]), int(size[1])
    return [(w >> s, h >> s) for s in range(scales)]


def nearest_divisible_sizes(size: Sequence[int], scales: int) -> list[tuple[int, int]]:
    """The sizes closest to ``size`` whose W and H are multiples of ``2^(scales−1)``, nearest first."""
    m = 1 << max(scales - 1, 0)

    def options(x: int) -> list[int]:
        lo, hi = (x // m) * m, -(-x // m) * m
        return sorted({v for v in (lo, hi) if v > 0}, key=lambda v: (abs(v - x), v))

    w, h = int(size[0]), int(size[1])
    combos = [(a, b) for a in options(w) for b in options(h)]
    return sorted(combos, key=lambda c: (abs(c[0] - w) + abs(c[1] - h), c))


def divisibility_problem(size: Sequence[int], scales: int) -> str | None:
    """None when W and H are divisible by ``2^(scales−1)``, else one line naming the nearest sizes that are."""
    if scales < 1:
        return f"--scales must be at least 1, got {scales}"
    m = 1 << (scales - 1)
    w, h = int(size[0]), int(size[1])
    if w % m == 0 and h % m == 0:
        return None
    near = ", ".join(f"{a}x{b}" for a, b in nearest_divisible_sizes(size, scales))
    return (
        f"size {w}x{h} is not divisible by {m} (2^(scales-1) for {scales} scales); "
        f"nearest sizes that are: {near} (or use fewer scales)"
    )


def pixel_centres(width: int, height: int):
    """Every pixel centre ``(u, v)`` as a float64 torch tensor ``(H, W, 2)``."""
    import torch

    v, u = torch.meshgrid(torch.arange(height, dtype=torch.float64),
                          torch.arange(width, dtype=torch.float64), indexing="ij")
    return torch.stack([u, v], -1)


def upsample_rays(rays, width: int, height: int):
    """A coarser table's rays ``(h, w, 3)`` at ``(width, height) = (2w, 2h)``, as a starting guess.

    The rays are sampled bilinearly at the finer pixel centres, by the resize rule of docs/design.md,
    Conventions. Fine u sits at coarse ``(u + 0.5)/2 − 0.5``. So fine pixels 2i and 2i+1 weigh coarse i
    by 3/4 and i∓1 by 1/4. The border is extrapolated linearly, not clamped. It is applied to x/z and
    y/z. Returns float32 rays ``(x/z, y/z, 1)``, ``(height, width, 3)``, not normalised. None when the
    sizes are not exactly twice, or are too small.
    """
    import torch

    r = torch.as_tensor(rays, dtype=torch.float32)
    h, w = r.shape[0], r.shape[1]
    if h < 2 or w < 2 or (2 * w, 2 * h) != (width, height):
        return None
    q = r[..., :2] / r[..., 2:]

    def double(a, dim: int):
        n = a.shape[dim]
        prev = torch.cat([2 * a.narrow(dim, 0, 1) - a.narrow(dim, 1, 1), a.narrow(dim, 0, n - 1)], dim)
        nxt = torch.cat([a.narrow(dim, 1, n - 1), 2 * a.narrow(dim, n - 1, 1) - a.narrow(dim, n - 2, 1)], dim)
        lo, hi = 0.75 * a + 0.25 * prev, 0.75 * a + 0.25 * nxt
        return torch.stack([lo, hi], dim + 1).flatten(dim, dim + 1)

    q = double(double(q, 0), 1)
    return torch.cat([q, torch.ones_like(q[..., :1])], -1)


def solve_scale(cam: Camera, guess=None) -> tuple[np.ndarray, np.ndarray, float]:
    """Rays float32 ``(H, W, 3)``, valid bool ``(H, W)`` and the round-trip maximum in px of ``cam``.

    The round trip is the Euclidean distance between each valid pixel centre and the float64 projection
    of its stored float32 ray. It is 0.0 when no pixel is valid. ``guess`` ``(H, W, 3)`` holds
    approximate rays for the iterative solvers: ``upsample_rays`` of the next coarser scale.
    """
    import torch

    with torch.no_grad():
        grid = pixel_centres(cam.width, cam.height)
        rays32, valid, err2 = cam.stored_rays(grid, guess)
        everywhere = bool(valid.all())
        if not everywhere:
            err2.masked_fill_(~valid, 0.0)
            # invalid pixels hold the optical axis (finite placeholder, never NaN)
            rays32[~valid] = torch.tensor([0.0, 0.0, 1.0], dtype=torch.float32)
        rt = math.sqrt(float(err2.max())) if bool(valid.any()) else 0.0
    if not math.isfinite(rt):
        rt = math.inf
    return rays32.numpy(), valid.numpy(), rt


def bake(camera: Camera, size: Sequence[int], scales: int = 4,
         crop: Sequence[int] | None = None,
         progress: Callable[[int, int], None] | None = None) -> Lut:
    """Bake the table of ``camera`` at ``size`` ``(W, H)`` with ``scales`` scales.

    ``camera`` is the calibration as read, at its own size. ``crop`` ``(x0, y0, w, h)`` is in its pixels
    and applied before the resize. ``progress(done, total)`` is called after each scale. ValueError for a
    size not divisible by ``2^(scales−1)``, or a crop that does not fit.
    """
    size = (int(size[0]), int(size[1]))
    if size[0] <= 0 or size[1] <= 0:
        raise ValueError(f"size must be positive, got {size[0]}x{size[1]}")
    problem = divisibility_problem(size, scales)
    if problem is not None:
        raise ValueError(problem)
    crop_t = tuple(int(c) for c in crop) if crop is not None else None
    train = training_camera(camera, size, crop_t)
    sizes = scale_sizes(size, scales)
    rays, valid, rts = [None] * scales, [None] * scales, [0.0] * scales
    guess = None
    for s in reversed(range(scales)):  # coarse to fine: each scale starts from the coarser one
        w, h = sizes[s]
        cam = train if s == 0 else train.scaled(w, h)
        if train.spec.uses_guess and s + 1 < scales:
            guess = upsample_rays(rays[s + 1], w, h)
        rays[s], valid[s], rts[s] = solve_scale(cam, guess)
        if progress is not None:
            progress(scales - s, scales)
    return Lut(camera=train, calibration=camera, crop=crop_t, rays_list=tuple(rays),
               valid_list=tuple(valid), roundtrip_list=tuple(rts), urdn_version=__version__)
