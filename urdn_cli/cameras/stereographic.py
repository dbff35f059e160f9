"""Stereographic model: r = 2·tan(θ/2). Parameters ``fx fy cx cy``. Domain θ < 180°."""

from __future__ import annotations

import math

import torch

from .model import RadialModel, Tensor


class Stereographic(RadialModel):
    name = "stereographic"
    params = ("fx", "fy", "cx", "cy")
    wide = True

    @classmethod
    def guesses(cls, f, c, rays, uv) -> list[list[float]]:
        return [[*f, *c]]

    @classmethod
    def radius(cls, p: Tensor, theta: Tensor) -> Tensor:
        return 2.0 * torch.tan(0.5 * theta)

    @classmethod
    def radius_derivative(cls, p: Tensor, theta: Tensor) -> Tensor:
        return 1.0 / torch.cos(0.5 * theta) ** 2

    @classmethod
    def max_radius(cls, p: Tensor) -> float:
        return math.inf

    @classmethod
    def max_theta(cls, p: Tensor) -> float:
        return math.pi

    @classmethod
    def theta_of_radius(cls, p: Tensor, r: Tensor) -> tuple[Tensor, Tensor]:
        """Closed form θ = 2·atan(r/2); every finite pixel has a ray."""
        theta = 2.0 * torch.atan(0.5 * r)
        return theta, torch.isfinite(theta)
