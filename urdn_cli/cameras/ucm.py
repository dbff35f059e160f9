"""The unified camera model of Mei and Geyer, in the paper's form: ``r = sin θ / (cos θ + ξ)``.

Parameters ``fx fy cx cy xi``. It is Kalibr's ``omni`` with no distortion. With radtan it is ``mei``.
The domain is ``cos θ > −min(ξ, 1/ξ)``. ``urdn_cli.calib`` converts Basalt's α form as ``ξ = α/(1−α)``,
``f = f_basalt/(1−α)``.
"""

from __future__ import annotations

import math

import torch

from .model import RadialModel, Tensor


class UCM(RadialModel):
    name = "ucm"
    params = ("fx", "fy", "cx", "cy", "xi")
    aliases = ("omni", "unified", "omni_none")  # Kalibr: omni-none (Basalt: ucm)
    wide = True
    limits = {"xi": (0.0, math.inf)}

    @classmethod
    def guesses(cls, f, c, rays, uv) -> list[list[float]]:
        """ξ across the family, from 0, pinhole-like, to 2. Each has the focal length matching near the axis."""
        (fx, fy), (cx, cy) = f, c
        return [[fx * (1 + xi), fy * (1 + xi), cx, cy, xi] for xi in (0.0, 0.5, 1.0, 2.0)]

    @classmethod
    def radius(cls, p: Tensor, theta: Tensor) -> Tensor:
        return torch.sin(theta) / (torch.cos(theta) + p[4])

    @classmethod
    def max_theta(cls, p: Tensor) -> float:
        xi = float(p[4].detach())
        m = min(xi, 1.0 / xi) if xi > 0 else 0.0
        return math.acos(-m)

    @classmethod
    def theta_of_radius(cls, p: Tensor, r: Tensor) -> tuple[Tensor, Tensor]:
        """Mei's closed form: ``factor = (ξ + √(1 + (1−ξ²) r²)) / (1 + r²)``, ``ray = (f·m, f − ξ)``."""
        xi = p[4]
        disc = 1 + (1 - xi * xi) * r * r
        ok = disc >= 0
        factor = (xi + torch.sqrt(torch.clamp(disc, min=0))) / (1 + r * r)
        theta = torch.atan2(factor * r, factor - xi)
        return theta, ok & (theta < cls.max_theta(p))

    @classmethod
    def validate(cls, values: dict[str, float]) -> None:
        super().validate(values)
        if values["xi"] < 0:
            raise ValueError(f"ucm: parameter xi must be >= 0, got {values['xi']}")
