"""The enhanced unified camera model: Khomutenko et al. 2016, Basalt's EUCM.

Parameters ``fx fy cx cy alpha beta``. ``r = sin θ / (cos θ + α(√(β sin²θ + cos²θ) − cos θ))``. The
inverse is Basalt's closed form. The domain ends where r(θ) stops growing.
"""

from __future__ import annotations

import math

import torch

from .model import RadialModel, Tensor


class EUCM(RadialModel):
    name = "eucm"
    params = ("fx", "fy", "cx", "cy", "alpha", "beta")
    aliases = ("extended_unified", "eucm_none")  # Kalibr: eucm-none (Basalt: eucm)
    wide = True
    limits = {"alpha": (0.0, 1.0), "beta": (1e-6, math.inf)}

    @classmethod
    def guesses(cls, f, c, rays, uv) -> list[list[float]]:
        """A few ``(α, β)`` spanning the family."""
        return [[*f, *c, a, b] for a, b in ((0.5, 1.0), (0.6, 1.1), (0.3, 1.0), (0.8, 0.5))]

    @classmethod
    def radius(cls, p: Tensor, theta: Tensor) -> Tensor:
        a, b = p[4], p[5]
        s, c = torch.sin(theta), torch.cos(theta)
        return s / (c + a * (torch.sqrt(b * s * s + c * c) - c))

    @classmethod
    def theta_of_radius(cls, p: Tensor, r: Tensor) -> tuple[Tensor, Tensor]:
        """``k = (1 − α²βr²) / (α√(1 − (2α−1)βr²) + 1 − α)``; the ray is ``∝ (m, k)``."""
        a, b = p[4], p[5]
        r2 = r * r
        disc = 1 - (2 * a - 1) * b * r2
        ok = disc >= 0
        k = (1 - a * a * b * r2) / (a * torch.sqrt(torch.clamp(disc, min=0)) + 1 - a)
        theta = torch.atan2(r, k)
        return theta, ok & (theta < cls.max_theta(p))

    @classmethod
    def validate(cls, values: dict[str, float]) -> None:
        super().validate(values)
        if not 0 <= values["alpha"] <= 1:
            raise ValueError(f"eucm: parameter alpha must be in [0, 1], got {values['alpha']}")
        if values["beta"] <= 0:
            raise ValueError(f"eucm: parameter beta must be > 0, got {values['beta']}")
