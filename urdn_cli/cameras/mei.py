"""Mei's unified model with radial-tangential distortion: Mei & Rives 2007, as in ``cv2.omnidir``.

Parameters ``fx fy cx cy xi k1 k2 p1 p2``. The point goes to the unit sphere. It then goes through the
centre shifted by ξ onto the normalised plane: ``m = (x, y) / (z + ξ‖X‖)``. The plane is distorted by
Brown-Conrady's radtan with k3 = 0: ``x_d = x(1 + k1r² + k2r⁴) + 2p1xy + p2(r² + 2x²)``, and ``y_d``
likewise with p1 ↔ p2. Then ``u = fx·x_d + cx`` and ``v = fy·y_d + cy``. It is Kalibr's ``omni-radtan``.
It is CamOdoCal's ``MEI``, whose gamma1 gamma2 u0 v0 are fx fy cx cy. It is ``cv2.omnidir`` with zero
skew. With k = p = 0 it is ``ucm``.

Domain: ``cos θ > −min(ξ, 1/ξ)``, the unified sphere's fold. On the plane, ``|m|²`` must be below the
sphere's rim, ``1/(ξ² − 1)`` for ξ > 1. It must also be below the radial fold of the distortion. The
distortion's Jacobian determinant must be positive, as in ``brown_conrady``: tangential terms bend
the 2-D fold. The inverse undistorts the plane with Brown-Conrady's Newton solver, to 1e-9 px. It then
lifts m to the sphere in closed form: ``factor = (ξ + √(1 + (1 − ξ²)|m|²)) / (1 + |m|²)`` and
``ray = (factor·m, factor − ξ)``.
"""

from __future__ import annotations

import math

import torch

from .brown_conrady import CHUNK, BrownConrady, _residual, radtan_vjp_parts
from .model import CONVERGED_PX, IDENTITY, TINY, Affine, CameraModel, ProjectVJP, Tensor, newton_dtype

#: largest |m| the fused projection keeps (clamping changes no valid point of a real lens)
_M_LIMIT = 1e6


def _cos_limit(xi: float) -> float:
    """Rays are in the domain when ``z/‖X‖`` exceeds this: ``−min(ξ, 1/ξ)``, or 0 for ξ = 0."""
    return -min(xi, 1.0 / xi) if xi > 0 else 0.0


class Mei(CameraModel):
    name = "mei"
    params = ("fx", "fy", "cx", "cy", "xi", "k1", "k2", "p1", "p2")
    aliases = ("omni_radtan", "unified_radtan", "omnidir")
    wide = True
    limits = {"xi": (0.0, math.inf)}

    @classmethod
    def unmasked_project(cls, p: Tensor, points: Tensor) -> Tensor:
        q = points[:, 2] + p[4] * torch.linalg.vector_norm(points, dim=-1)
        xd, yd = BrownConrady.distort(cls.radtan(p), points[:, 0] / q, points[:, 1] / q)
        return torch.stack([p[0] * xd + p[2], p[1] * yd + p[3]], -1)

    @classmethod
    def guesses(cls, f, c, rays, uv) -> list[list[float]]:
        """``ucm``'s starts with no distortion."""
        (fx, fy), (cx, cy) = f, c
        return [[fx * (1 + xi), fy * (1 + xi), cx, cy, xi, 0, 0, 0, 0] for xi in (0.0, 0.5, 1.0, 2.0)]

    # ----- pieces shared with Brown-Conrady -----
    @classmethod
    def radtan(cls, p: Tensor) -> Tensor:
        """The distortion's Brown-Conrady parameters, ``fx fy cx cy k1 k2 p1 p2 k3=0``.

        They are ``(9,)`` for ``p`` ``(9,)``, and ``(9, N)`` for ``p`` ``(9, N)``.
        """
        return torch.cat([p[:4], p[5:9], p.new_zeros((1,) + tuple(p.shape[1:]))])

    @classmethod
    def max_r2(cls, p: Tensor) -> float:
        """Largest |m|² on the normalised plane: the sphere's rim or the distortion's radial fold."""
        xi = float(p[4])
        rim = 1.0 / (xi * xi - 1.0) if xi > 1 else math.inf
        return min(rim, BrownConrady.max_r2(cls.radtan(p.detach().double().cpu())))

    @classmethod
    def max_theta(cls, p: Tensor) -> float:
        xi = float(p[4])
        r2 = cls.max_r2(p)
        if not math.isfinite(r2):
            return math.acos(-min(xi, 1.0))
        factor = (xi + math.sqrt(max(1.0 + (1.0 - xi * xi) * r2, 0.0))) / (1.0 + r2)
        return min(math.atan2(factor * math.sqrt(r2), factor - xi), math.acos(_cos_limit(xi)))

    @classmethod
    def max_radius(cls, p: Tensor) -> float:
        """The distorted radius in focal units at the edge of the plane's domain; inf when unbounded."""
        r2 = cls.max_r2(p)
        if not math.isfinite(r2):
            return math.inf
        k1, k2 = float(p[5]), float(p[6])
        return math.sqrt(r2) * (1 + r2 * (k1 + r2 * k2))

    @classmethod
    def _in_domain(cls, p: Tensor, x: Tensor, y: Tensor) -> Tensor:
        """Plane points ``(x, y)``, each ``(...)``, inside ``|m|² < max_r2`` with a positive distortion Jacobian."""
        a, b, c, d = BrownConrady._jacobian(cls.radtan(p), x, y)
        return ((x * x + y * y) < cls.max_r2(p)) & (a * d - b * c > 0)

    # ----- contract -----
    @classmethod
    def project(cls, p: Tensor, points: Tensor) -> tuple[Tensor, Tensor]:
        """``(..., 3) -> (..., 2), (...)``."""
        xi = p[4]
        x, y, z = points[..., 0], points[..., 1], points[..., 2]
        n = torch.sqrt(x * x + y * y + z * z)
        q = z + xi * n
        with torch.no_grad():
            valid = (n > TINY) & (z > _cos_limit(float(xi)) * n) & (q > TINY)
        qs = torch.where(valid, q, torch.ones_like(q))
        mx, my = x / qs, y / qs
        with torch.no_grad():
            valid = valid & cls._in_domain(p.detach(), mx.detach(), my.detach())
        mx = torch.where(valid, mx, torch.zeros_like(mx))
        my = torch.where(valid, my, torch.zeros_like(my))
        xd, yd = BrownConrady.distort(cls.radtan(p), mx, my)
        return torch.stack([p[0] * xd + p[2], p[1] * yd + p[3]], -1), valid

    @classmethod
    def project_vjp(cls, p: Tensor, points: Tensor, affine: Affine = IDENTITY) -> ProjectVJP:
        """Let ``n = ‖X‖``, ``q = z + ξn`` and ``m = (x, y)/q``. Let the distortion Jacobian be ``(a, b; b, d)``.

        With ``Gu = su·fx·gu`` and ``Gv = sv·fy·gv``: ``ga = (a·Gu + b·Gv)/q`` and ``gb = (b·Gu + d·Gv)/q``. With
        ``w = ga·mx + gb·my``: ``gX = ga − w·ξx/n``, ``gY = gb − w·ξy/n`` and ``gZ = −w·(1 + ξz/n)``.
        """
        su, ou, sv, ov = affine
        with torch.no_grad():
            fx, fy, cx, cy, xi, k1, k2, p1, p2 = (float(t) for t in p.tolist())
            x, y, z = points[..., 0], points[..., 1], points[..., 2]
            n = torch.addcmul(torch.addcmul(x * x, y, y), z, z).sqrt_()
            q = torch.add(z, n, alpha=xi)
            valid = (n > TINY) & (z > _cos_limit(xi) * n) & (q > TINY)
            iq = torch.where(valid, q, math.inf).reciprocal_()  # 0 where invalid
            mx = torch.mul(x, iq).clamp_(-_M_LIMIT, _M_LIMIT)
            my = torch.mul(y, iq).clamp_(-_M_LIMIT, _M_LIMIT)
            uv, valid, a, b, d = radtan_vjp_parts(mx, my, (k1, k2, p1, p2, 0.0), valid, cls.max_r2(p),
                                                  (fx, fy, cx, cy), affine, iq)
            inv_n = n.clamp_(min=TINY).reciprocal_().mul_(xi)  # ξ/n
            ex, ey = x * inv_n, y * inv_n
            ez = torch.mul(z, inv_n).add_(1.0)

        def vjp(gu: Tensor, gv: Tensor) -> tuple[Tensor, Tensor, Tensor]:
            gu, gv = gu * (su * fx), gv * (sv * fy)
            ga = torch.mul(a, gu).addcmul_(b, gv)
            gb = torch.mul(b, gu).addcmul_(d, gv)
            w = torch.mul(ga, mx).addcmul_(gb, my)
            return torch.addcmul(ga, w, ex, value=-1.0), torch.addcmul(gb, w, ey, value=-1.0), (w * ez).neg_()

        return uv, valid, vjp

    @classmethod
    def unproject(cls, p: Tensor, uv: Tensor) -> tuple[Tensor, Tensor]:
        """``(..., 2) -> (..., 3), (...)``: undistort the plane, then lift to the sphere.

        The undistortion is Newton in float64, to 1e-9 px. A final differentiable Newton step gives
        implicit-function gradients.
        """
        fx, fy, cx, cy, xi = p[0], p[1], p[2], p[3], p[4]
        work = newton_dtype(uv.dtype)
        pd = p.detach().to(work)
        bc = cls.radtan(pd)
        xd = ((uv[..., 0] - cx) / fx).detach().to(work)
        yd = ((uv[..., 1] - cy) / fy).detach().to(work)
        with torch.no_grad():
            shape = xd.shape
            xs, ys, oks = [], [], []
            for a, b in zip(xd.reshape(-1).split(CHUNK), yd.reshape(-1).split(CHUNK), strict=True):
                x, y, err = BrownConrady._solve(bc, a, b)
                # one more float64 step: near the sphere's rim the lift amplifies the plane's error
                x, y = BrownConrady._newton_update(bc, x, y, *_residual(bc, x, y, a, b), damp=False)
                xs.append(x)
                ys.append(y)
                oks.append(torch.isfinite(err) & (err <= CONVERGED_PX[torch.float64]) & cls._in_domain(pd, x, y))
            x = torch.cat(xs).reshape(shape)
            y = torch.cat(ys).reshape(shape)
            converged = torch.cat(oks).reshape(shape)
        x, y = BrownConrady.implicit_step(cls.radtan(p), uv, x.to(uv.dtype), y.to(uv.dtype))
        x = torch.where(converged, x, torch.zeros_like(x))
        y = torch.where(converged, y, torch.zeros_like(y))
        r2 = x * x + y * y
        factor = (xi + torch.sqrt(torch.clamp(1 + (1 - xi * xi) * r2, min=0))) / (1 + r2)
        ray = torch.stack([factor * x, factor * y, factor - xi], -1)
        ray = ray / torch.sqrt((ray * ray).sum(-1, keepdim=True))
        return ray, converged

    @classmethod
    def validate(cls, values: dict[str, float]) -> None:
        super().validate(values)
        if values["xi"] < 0:
            raise ValueError(f"mei: parameter xi must be >= 0, got {values['xi']}")
