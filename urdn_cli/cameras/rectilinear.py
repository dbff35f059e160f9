"""Rectilinear (pinhole) model: r = tan θ. Parameters ``fx fy cx cy``."""

from __future__ import annotations

import math

import torch

from .model import IDENTITY, TINY, Affine, ProjectVJP, RadialModel, Tensor, normalize


class Rectilinear(RadialModel):
    name = "rectilinear"
    params = ("fx", "fy", "cx", "cy")
    aliases = ("pinhole", "pinhole_none")  # Basalt: pinhole; Kalibr: pinhole-none

    @classmethod
    def radius(cls, p: Tensor, theta: Tensor) -> Tensor:
        return torch.tan(theta)

    @classmethod
    def radius_derivative(cls, p: Tensor, theta: Tensor) -> Tensor:
        return 1.0 / torch.cos(theta) ** 2

    @classmethod
    def max_radius(cls, p: Tensor) -> float:
        return math.inf

    @classmethod
    def max_theta(cls, p: Tensor) -> float:
        return math.pi / 2

    @classmethod
    def unmasked_project(cls, p: Tensor, points: Tensor) -> Tensor:
        z = points[:, 2]
        return torch.stack([p[0] * points[:, 0] / z + p[2], p[1] * points[:, 1] / z + p[3]], -1)

    @classmethod
    def guesses(cls, f, c, rays, uv) -> list[list[float]]:
        return [[*f, *c]]

    @classmethod
    def project(cls, p: Tensor, points: Tensor) -> tuple[Tensor, Tensor]:
        """``(..., 3) -> (..., 2), (...)``: u = fx·x/z + cx. Valid for z > 0."""
        fx, fy, cx, cy = cls.focal(p)
        z = points[..., 2]
        valid = z > TINY
        zs = torch.where(valid, z, torch.ones_like(z))
        u = fx * points[..., 0] / zs + cx
        v = fy * points[..., 1] / zs + cy
        uv = torch.stack([u, v], -1)
        return torch.where(valid.unsqueeze(-1), uv, torch.stack([cx + 0 * u, cy + 0 * v], -1)), valid

    @classmethod
    def project_vjp(cls, p: Tensor, points: Tensor, affine: Affine = IDENTITY) -> ProjectVJP:
        """u = fx·X/Z + cx: ∂u/∂X = fx/Z, ∂u/∂Z = −fx·x/Z with x = X/Z (v likewise), zero for Z ≤ 0."""
        su, ou, sv, ov = affine
        with torch.no_grad():
            fx, fy, cx, cy = (float(t) for t in cls.focal(p))
            z = points[..., 2]
            valid = z > TINY
            iz = torch.where(valid, z, math.inf).reciprocal_()  # 0 where invalid
            x, y = points[..., 0] * iz, points[..., 1] * iz
            uv = points.new_empty(*z.shape, 2)
            torch.add(x.new_tensor(su * cx + ou), x, alpha=su * fx, out=uv[..., 0])
            torch.add(y.new_tensor(sv * cy + ov), y, alpha=sv * fy, out=uv[..., 1])

        def vjp(gu: Tensor, gv: Tensor) -> tuple[Tensor, Tensor, Tensor]:
            gx, gy = gu * iz, gv * iz
            gx.mul_(su * fx)
            gy.mul_(sv * fy)
            return gx, gy, torch.mul(x, gx).addcmul_(y, gy).neg_()

        return uv, valid, vjp

    @classmethod
    def unproject(cls, p: Tensor, uv: Tensor) -> tuple[Tensor, Tensor]:
        """``(..., 2) -> (..., 3), (...)``: the normalised (mx, my, 1). Valid everywhere."""
        mx, my = cls.normalised(p, uv)
        ray = normalize(torch.stack([mx, my, torch.ones_like(mx)], -1))
        return ray, torch.isfinite(ray).all(-1)
