"""Sigmoid -> metres.

Rectilinear-family cameras (z-depth): D = 1 / (x·σ + y) with x = 1/min − 1/max, y = 1/max, so σ = 0
gives ``max`` and σ = 1 gives ``min`` (Monodepth2's disparity scaling). Fisheye models (distance
along the ray): D = x·σ + y with x = max − min, y = min. Both span [min, max] (default [0.1, 100]).
"""

from __future__ import annotations

import torch

from ..cameras import MODELS, canonical

OUTPUTS = ("depth", "distance")


def default_output(model: str) -> str:
    """``"distance"`` for models that handle rays past 90° (fisheye), else ``"depth"``."""
    return "distance" if MODELS[canonical(model)].wide else "depth"


def run_output(models) -> str:
    """``model.output = auto`` for a run whose training cameras have the camera ``models``: ``"distance"``
    when they span more than one model family (one quantity, the range along the ray, for every lens of
    the run), else ``default_output`` of the first (a run of one family is unchanged)."""
    families = list(dict.fromkeys(canonical(m) for m in models))
    if not families:
        raise ValueError("a run needs at least one camera")
    return "distance" if len(families) > 1 else default_output(families[0])


def sigmoid_to_metres(sigma: torch.Tensor, output: str, min_depth: float = 0.1, max_depth: float = 100.0):
    """``(...)`` sigmoid in [0, 1] -> metres ``(...)`` in [min_depth, max_depth]."""
    if not 0 < min_depth < max_depth:
        raise ValueError(f"depth range must satisfy 0 < min < max, got [{min_depth}, {max_depth}]")
    if output == "depth":
        lo, hi = 1.0 / max_depth, 1.0 / min_depth
        return 1.0 / (lo + (hi - lo) * sigma)
    if output == "distance":
        return min_depth + (max_depth - min_depth) * sigma
    raise ValueError(f"output must be one of {OUTPUTS}, got {output!r}")


def metres_to_sigmoid(metres: torch.Tensor, output: str, min_depth: float = 0.1, max_depth: float = 100.0):
    """Inverse of ``sigmoid_to_metres``: ``(...)`` metres in [min, max] -> sigmoid ``(...)`` in [0, 1]."""
    if output == "depth":
        lo, hi = 1.0 / max_depth, 1.0 / min_depth
        return (1.0 / metres - lo) / (hi - lo)
    if output == "distance":
        return (metres - min_depth) / (max_depth - min_depth)
    raise ValueError(f"output must be one of {OUTPUTS}, got {output!r}")


def depth_to_distance(depth: torch.Tensor, rays: torch.Tensor) -> torch.Tensor:
    """z-depth ``(B, 1, H, W)`` + unit rays ``(H, W, 3)`` -> distance along the ray ``(B, 1, H, W)``.

    distance = depth / ray_z (rays with ray_z <= 0 have no z-depth: 0 is returned there)."""
    rz = rays[..., 2].to(depth)
    ok = rz > 1e-6
    return torch.where(ok, depth / torch.where(ok, rz, torch.ones_like(rz)), torch.zeros_like(depth))


def distance_to_depth(distance: torch.Tensor, rays: torch.Tensor) -> torch.Tensor:
    """Distance along the ray ``(B, 1, H, W)`` + unit rays ``(H, W, 3)`` -> z-depth ``(B, 1, H, W)``
    (negative behind the camera: rays past 90°)."""
    return distance * rays[..., 2].to(distance)
