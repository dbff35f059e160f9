"""WoodScape radial polynomial: ρ = k1θ + k2θ² + k3θ³ + k4θ⁴ in pixels.

Parameters ``k1 k2 k3 k4 cx cy aspect_ratio``; u = cx + ρ·cos φ, v = cy + aspect_ratio·ρ·sin φ.
The inverse is safeguarded Newton on θ (never per-pixel polynomial roots).
"""

from __future__ import annotations

import math

import numpy as np
import torch

from .model import RadialModel, Tensor, focal_radius, incidence, lstsq


class Polynomial(RadialModel):
    name = "polynomial"
    params = ("k1", "k2", "k3", "k4", "cx", "cy", "aspect_ratio")
    aliases = ("radial_poly", "woodscape")
    wide = True
    limits = {"k1": (1e-6, math.inf), "aspect_ratio": (1e-6, math.inf)}

    @classmethod
    def guesses(cls, f, c, rays, uv) -> list[list[float]]:
        """An equidistant lens, and k1..k4 from a linear fit of the radial profile in pixels."""
        (fx, fy), (cx, cy) = f, c
        th = incidence(rays)
        k = lstsq(np.stack([th, th**2, th**3, th**4], -1), focal_radius(uv, f, c) * fx)
        k[0] = max(k[0], 1e-3)
        return [[fx, 0, 0, 0, cx, cy, fy / fx], [*k, cx, cy, fy / fx]]

    @classmethod
    def focal(cls, p: Tensor) -> tuple[Tensor, Tensor, Tensor, Tensor]:
        return torch.ones_like(p[0]), p[6], p[4], p[5]

    @classmethod
    def radius(cls, p: Tensor, theta: Tensor) -> Tensor:
        return theta * (p[0] + theta * (p[1] + theta * (p[2] + theta * p[3])))

    @classmethod
    def radius_derivative(cls, p: Tensor, theta: Tensor) -> Tensor:
        return p[0] + theta * (2 * p[1] + theta * (3 * p[2] + theta * 4 * p[3]))

    @classmethod
    def validate(cls, values: dict[str, float]) -> None:
        super().validate(values)
        if values["aspect_ratio"] <= 0:
            raise ValueError(f"polynomial: parameter aspect_ratio must be > 0, got {values['aspect_ratio']}")
        if values["k1"] <= 0:
            raise ValueError(f"polynomial: parameter k1 must be > 0 (pixels per radian), got {values['k1']}")

    @classmethod
    def scale_params(cls, values: dict[str, float], sx: float, sy: float) -> dict[str, float]:
        out = dict(values)
        for k in ("k1", "k2", "k3", "k4"):
            out[k] = values[k] * sx
        out["aspect_ratio"] = values["aspect_ratio"] * sy / sx
        out["cx"] = (values["cx"] + 0.5) * sx - 0.5
        out["cy"] = (values["cy"] + 0.5) * sy - 0.5
        return out
