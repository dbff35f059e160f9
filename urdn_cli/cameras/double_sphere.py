"""The Double Sphere model of Usenko et al. 2018.

Parameters ``fx fy cx cy xi alpha``. ``r = sin θ / (α√(sin²θ + (ξ + cos θ)²) + (1−α)(ξ + cos θ))``.
The inverse is the paper's closed form. The domain ends where r(θ) stops growing: ``z > −w2·‖X‖``.
"""

from __future__ import annotations

import math

import torch

from .model import IDENTITY, TINY, Affine, ProjectVJP, RadialModel, Tensor, scaled_radial_uv


class DoubleSphere(RadialModel):
    name = "double_sphere"
    params = ("fx", "fy", "cx", "cy", "xi", "alpha")
    aliases = ("ds", "ds_none")  # Basalt: ds; Kalibr: ds-none
    wide = True
    limits = {"alpha": (0.0, 1.0), "xi": (-1.0 + 1e-6, math.inf)}

    @classmethod
    def guesses(cls, f, c, rays, uv) -> list[list[float]]:
        """A few ``(ξ, α)`` spanning the family, each with the focal length matching near the axis."""
        (fx, fy), (cx, cy) = f, c
        return [[fx * (1 + xi), fy * (1 + xi), cx, cy, xi, a]
                for xi, a in ((0.0, 0.5), (-0.2, 0.57), (0.3, 0.6), (0.0, 0.7))]

    @classmethod
    def radius(cls, p: Tensor, theta: Tensor) -> Tensor:
        xi, a = p[4], p[5]
        s, c = torch.sin(theta), torch.cos(theta)
        zc = xi + c
        return s / (a * torch.sqrt(s * s + zc * zc) + (1 - a) * zc)

    @classmethod
    def radius_derivative(cls, p: Tensor, theta: Tensor) -> Tensor:
        return cls.radius_and_derivative(p, theta)[1]

    @classmethod
    def radius_and_derivative(cls, p: Tensor, theta: Tensor) -> tuple[Tensor, Tensor]:
        """r and ``dr/dθ = (cos θ·den − sin θ·den′)/den²``.

        Here ``den′ = −sin θ·(αξ/q + 1 − α)``, ``q = √(sin²θ + (ξ + cos θ)²)`` and ``den = α·q + (1 − α)(ξ + cos θ)``.
        """
        xi, a = float(p[4]), float(p[5])
        s, c = torch.sin(theta), torch.cos(theta)
        zc = c + xi
        q = torch.addcmul(s * s, zc, zc).sqrt_()
        den = torch.add(zc, q, alpha=a / (1 - a)).mul_(1 - a) if a < 1 else q * a
        r = s / den
        dden = torch.reciprocal(q).mul_(a * xi).add_(1 - a).mul_(s).neg_()
        dr = (c * den).addcmul_(s, dden, value=-1.0).div_(den.square_())
        return r, dr

    @classmethod
    def theta_of_radius(cls, p: Tensor, r: Tensor) -> tuple[Tensor, Tensor]:
        """``mz = (1 − α²r²)/(α√(1 − (2α−1)r²) + 1 − α)``; the ray is ``∝ k·(m, mz) − (0, 0, ξ)``."""
        xi, a = p[4], p[5]
        r2 = r * r
        disc = 1 - (2 * a - 1) * r2
        mz = (1 - a * a * r2) / (a * torch.sqrt(torch.clamp(disc, min=0)) + 1 - a)
        disc2 = mz * mz + (1 - xi * xi) * r2
        k = (mz * xi + torch.sqrt(torch.clamp(disc2, min=0))) / (mz * mz + r2)
        theta = torch.atan2(k * r, k * mz - xi)
        return theta, (disc >= 0) & (disc2 >= 0) & (theta < cls.max_theta(p))

    @classmethod
    def project_vjp(cls, p: Tensor, points: Tensor, affine: Affine = IDENTITY) -> ProjectVJP:
        """Usenko's trigonometry-free form.

        ``n = ‖X‖``, ``q = ξn + z``, ``d2 = √(x² + y² + q²)``, ``den = α·d2 + (1 − α)·q`` and ``u = cx + fx·x/den``.
        With ``s = 1/den``, ``A = α/d2``, ``C = α·q/d2 + 1 − α`` and ``E = A + C·ξ/n``: ``∂s/∂x = −s²·E·x``,
        ``∂s/∂y = −s²·E·y`` and ``∂s/∂z = −s²·C·(ξ·z/n + 1)``. Valid as for ``project``: θ below the fold,
        tested as ``z > cos(θmax)·n``.
        """
        with torch.no_grad():
            fx, fy, cx, cy, xi, a = (float(t) for t in p.tolist())
            x, y, z = points[..., 0], points[..., 1], points[..., 2]
            rho2 = torch.addcmul(x * x, y, y)
            n = torch.addcmul(rho2, z, z).sqrt_()
            tmax = cls.max_theta(p)
            valid = n > TINY
            if tmax < math.pi:
                valid &= z > math.cos(tmax) * n
            n.clamp_(min=TINY)
            q = torch.add(z, n, alpha=xi)
            d2 = torch.addcmul(rho2, q, q).sqrt_().clamp_(min=TINY)
            s = torch.add(q, d2, alpha=a / (1 - a)).mul_(1 - a) if a < 1 else d2 * a
            valid &= s > TINY
            s.masked_fill_(~valid, math.inf).reciprocal_()  # s = 1/den; 0 where invalid: uv = (cx, cy)
            uv, mu, mv = scaled_radial_uv(x, y, s, valid, (fx, fy, cx, cy), affine)
            c = (q * a).div_(d2).add_(1 - a)  # C
            s2 = s * s
            e = torch.reciprocal(d2).mul_(a).addcmul_(c, n.reciprocal(), value=xi).mul_(s2)  # s²·E
            cz = torch.div(z, n).mul_(xi).add_(1.0).mul_(c).mul_(s2)  # s²·C·(ξz/n + 1)

        def vjp(gu: Tensor, gv: Tensor) -> tuple[Tensor, Tensor, Tensor]:
            gu, gv = gu * mu, gv * mv  # zero where invalid
            ew = torch.mul(x, gu).addcmul_(y, gv)  # x·gu + y·gv
            gz = cz * ew
            ew.mul_(e)
            return torch.addcmul(s * gu, x, ew, value=-1.0), torch.addcmul(s * gv, y, ew, value=-1.0), gz.neg_()

        return uv, valid, vjp

    @classmethod
    def validate(cls, values: dict[str, float]) -> None:
        super().validate(values)
        if not 0 <= values["alpha"] <= 1:
            raise ValueError(f"double_sphere: parameter alpha must be in [0, 1], got {values['alpha']}")
        if values["xi"] <= -1:
            raise ValueError(f"double_sphere: parameter xi must be > -1, got {values['xi']}")
