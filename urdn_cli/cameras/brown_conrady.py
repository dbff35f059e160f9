"""The Brown-Conrady model: OpenCV's ``plumb_bob``, also called ``radtan``.

Parameters ``fx fy cx cy k1 k2 p1 p2 k3``. With ``x = X/Z``, ``y = Y/Z`` and ``r² = x² + y²``, OpenCV's
distortion is ``x_d = x·(1 + k1r² + k2r⁴ + k3r⁶) + 2p1xy + p2(r² + 2x²)``. ``y_d`` is likewise, with
p1 ↔ p2. The domain is z > 0 with r below the radial fold. There the radial map ``r·(1 + k1r² + …)``
stops growing, and that radius gives ``max_theta``. The 2-D map's Jacobian determinant must also be
positive. Tangential terms bend that fold slightly away from the radial one. Past it the map is not
one-to-one. The inverse is Newton on the 2-D map, with an analytic Jacobian and a convergence test.
"""

from __future__ import annotations

import math

import numpy as np
import torch

from .model import (
    CONVERGED_PX,
    IDENTITY,
    TINY,
    Affine,
    CameraModel,
    ProjectVJP,
    Tensor,
    cached_fold_theta,
    focal_radius,
    incidence,
    lstsq,
    newton_dtype,
)

#: pixels per solver chunk: smaller temporaries that the allocator reuses (measured: docs/tuning.md)
CHUNK = 262144
#: stored round trip, in px per px of focal length, below which a polish step from a guess is
#: accepted (float32 rounding of a ray alone is up to ~4e-8 of it: 4e-5 px at KITTI's 960 px focal
#: length); in normalised units, so that tiny tables are held to the same ray accuracy (~1e-7)
POLISHED = 8e-8


def _residual(p: Tensor, x: Tensor, y: Tensor, xd: Tensor, yd: Tensor) -> tuple[Tensor, Tensor]:
    """``distort(x, y) − (xd, yd)`` with constant parameters, fused in place: the solver's hot loop."""
    _, _, _, _, k1, k2, p1, p2, k3 = (float(t) for t in p)
    x2, y2, xy = x * x, y * y, x * y
    r2 = x2 + y2
    rad = (k3 * r2).add_(k2).mul_(r2).add_(k1).mul_(r2).add_(1.0)
    ex = (x * rad).add_(xy, alpha=2 * p1).add_(r2, alpha=p2).add_(x2, alpha=2 * p2).sub_(xd)
    ey = rad.mul_(y).add_(xy, alpha=2 * p2).add_(r2, alpha=p1).add_(y2, alpha=2 * p1).sub_(yd)
    return ex, ey


def fused_radtan(x: Tensor, y: Tensor, k: tuple[float, ...]) -> tuple[Tensor, ...]:
    """The radial-tangential distortion at normalised points x, y, each ``(...)``, fused with its Jacobian.

    The coefficients ``k = (k1, k2, p1, p2, k3)`` are constant, with no autograd. The Jacobian is
    ``(a, b; b, d)``. Returns ``(xd, yd, a, b, d, r²)``, each ``(...)``. Brown-Conrady's and Mei's
    ``project_vjp`` share it.
    """
    k1, k2, p1, p2, k3 = k
    x2, y2, xy = x * x, y * y, x * y
    r2 = x2 + y2
    rad = (k3 * r2).add_(k2).mul_(r2).add_(k1).mul_(r2).add_(1.0)
    drad = (3 * k3 * r2).add_(2 * k2).mul_(r2).add_(k1).mul_(2.0)  # 2·d rad / d r2
    a = torch.addcmul(rad, x2, drad).add_(y, alpha=2 * p1).add_(x, alpha=6 * p2)
    b = torch.mul(xy, drad).add_(x, alpha=2 * p1).add_(y, alpha=2 * p2)
    d = torch.addcmul(rad, y2, drad).add_(y, alpha=6 * p1).add_(x, alpha=2 * p2)
    xd = torch.mul(x, rad).add_(xy, alpha=2 * p1).add_(r2, alpha=p2).add_(x2, alpha=2 * p2)
    yd = rad.mul_(y).add_(xy, alpha=2 * p2).add_(r2, alpha=p1).add_(y2, alpha=2 * p1)
    return xd, yd, a, b, d, r2


def radtan_vjp_parts(x: Tensor, y: Tensor, k: tuple[float, ...], valid: Tensor, max_r2: float,
                     focal: tuple[float, float, float, float], affine: Affine,
                     inv_scale: Tensor) -> tuple[Tensor, Tensor, Tensor, Tensor, Tensor]:
    """The shared middle of Brown-Conrady's and Mei's ``project_vjp``.

    It distorts normalised x, y, each ``(...)``, by ``fused_radtan``. It narrows ``valid`` to
    ``r² < max_r2`` with a positive Jacobian determinant. It maps to pixels through
    ``focal = (fx, fy, cx, cy)`` and ``affine``. It scales the Jacobian ``a, b, d`` in place by
    ``inv_scale``, which is 1/z or 1/q, zeroed where invalid. Returns ``uv`` ``(..., 2)``, ``valid``,
    ``a``, ``b`` and ``d``.
    """
    fx, fy, cx, cy = focal
    su, ou, sv, ov = affine
    xd, yd, a, b, d, r2 = fused_radtan(x, y, k)
    valid = valid & (r2 < max_r2) & (torch.mul(a, d).addcmul_(b, b, value=-1.0) > 0)
    uv = x.new_empty(*x.shape, 2)
    torch.add(xd.new_tensor(su * cx + ou), xd, alpha=su * fx, out=uv[..., 0])
    torch.add(yd.new_tensor(sv * cy + ov), yd, alpha=sv * fy, out=uv[..., 1])
    s = inv_scale.masked_fill_(~valid, 0.0)
    return uv, valid, a.mul_(s), b.mul_(s), d.mul_(s)


class BrownConrady(CameraModel):
    name = "brown_conrady"
    params = ("fx", "fy", "cx", "cy", "k1", "k2", "p1", "p2", "k3")
    aliases = ("opencv", "radtan", "plumb_bob", "pinhole_radtan")
    uses_guess = True

    @classmethod
    def unmasked_project(cls, p: Tensor, points: Tensor) -> Tensor:
        xd, yd = cls.distort(p, points[:, 0] / points[:, 2], points[:, 1] / points[:, 2])
        return torch.stack([p[0] * xd + p[2], p[1] * yd + p[3]], -1)

    @classmethod
    def guesses(cls, f, c, rays, uv) -> list[list[float]]:
        """No distortion, and k1 k2 k3 from a linear fit of the radial profile to rays below 85°."""
        th = incidence(rays)
        m = th < math.radians(85)
        t = np.tan(th[m])
        k = lstsq(np.stack([t**3, t**5, t**7], -1), focal_radius(uv, f, c)[m] - t) if m.sum() > 3 else np.zeros(3)
        return [[*f, *c, 0, 0, 0, 0, 0], [*f, *c, k[0], k[1], 0, 0, k[2]]]

    @classmethod
    def radius(cls, p: Tensor, theta: Tensor) -> Tensor:
        """The radial part only: ``r_d(θ) = tan θ·(1 + k1 tan²θ + k2 tan⁴θ + k3 tan⁶θ)``. Shape preserved."""
        r = torch.tan(theta)
        s = r * r
        return r * (1 + s * (p[4] + s * (p[5] + s * p[8])))

    @classmethod
    def max_theta(cls, p: Tensor) -> float:
        return cached_fold_theta(cls, p, math.pi / 2)

    @classmethod
    def max_r2(cls, p: Tensor) -> float:
        t = cls.max_theta(p)
        return math.tan(t) ** 2 if t < math.pi / 2 else math.inf

    @classmethod
    def distort(cls, p: Tensor, x: Tensor, y: Tensor) -> tuple[Tensor, Tensor]:
        """Normalised undistorted ``(x, y)`` -> distorted ``(x_d, y_d)``. ``(...) -> (...), (...)``."""
        k1, k2, p1, p2, k3 = p[4], p[5], p[6], p[7], p[8]
        r2 = x * x + y * y
        rad = 1 + r2 * (k1 + r2 * (k2 + r2 * k3))
        xd = x * rad + 2 * p1 * x * y + p2 * (r2 + 2 * x * x)
        yd = y * rad + p1 * (r2 + 2 * y * y) + 2 * p2 * x * y
        return xd, yd

    @classmethod
    def project(cls, p: Tensor, points: Tensor) -> tuple[Tensor, Tensor]:
        """``(..., 3) -> (..., 2), (...)``. Valid for z > 0 inside the radial fold."""
        fx, fy, cx, cy = p[0], p[1], p[2], p[3]
        z = points[..., 2]
        front = z > TINY
        zs = torch.where(front, z, torch.ones_like(z))
        x = points[..., 0] / zs
        y = points[..., 1] / zs
        with torch.no_grad():
            valid = front & cls._in_domain(p, x.detach(), y.detach())
        x = torch.where(valid, x, torch.zeros_like(x))
        y = torch.where(valid, y, torch.zeros_like(y))
        xd, yd = cls.distort(p, x, y)
        return torch.stack([fx * xd + cx, fy * yd + cy], -1), valid

    @classmethod
    def project_vjp(cls, p: Tensor, points: Tensor, affine: Affine = IDENTITY) -> ProjectVJP:
        """Uses ``x = X/Z``, ``y = Y/Z`` and the distortion Jacobian ``(a, b; b, d)``.

        The validity test needs that Jacobian anyway. ``∂u/∂X = fx·a/Z``, ``∂u/∂Y = fx·b/Z``,
        ``∂v/∂X = fy·b/Z``, ``∂v/∂Y = fy·d/Z``, and ``gZ = −(x·gX + y·gY)``. x and y are first clamped to
        the fold radius. That changes no valid point and keeps every intermediate finite.
        """
        su, ou, sv, ov = affine
        with torch.no_grad():
            fx, fy, cx, cy, k1, k2, p1, p2, k3 = (float(t) for t in p.tolist())
            z = points[..., 2]
            front = z > TINY
            iz = torch.where(front, z, math.inf).reciprocal_()  # 0 behind the camera
            max_r2 = cls.max_r2(p)
            lim = math.sqrt(max_r2) if math.isfinite(max_r2) else 1e3
            x = torch.mul(points[..., 0], iz).clamp_(-lim, lim)
            y = torch.mul(points[..., 1], iz).clamp_(-lim, lim)
            uv, valid, a, b, d = radtan_vjp_parts(x, y, (k1, k2, p1, p2, k3), front, max_r2, (fx, fy, cx, cy),
                                                  affine, iz)

        def vjp(gu: Tensor, gv: Tensor) -> tuple[Tensor, Tensor, Tensor]:
            gu, gv = gu * (su * fx), gv * (sv * fy)
            gx = torch.mul(a, gu).addcmul_(b, gv)
            gy = torch.mul(b, gu).addcmul_(d, gv)
            return gx, gy, torch.mul(x, gx).addcmul_(y, gy).neg_()

        return uv, valid, vjp

    @classmethod
    def implicit_step(cls, p: Tensor, uv: Tensor, x: Tensor, y: Tensor) -> tuple[Tensor, Tensor]:
        """The solved undistorted ``(x, y)``, each ``(...)``, of pixels ``uv`` ``(..., 2)``.

        One Newton step is taken with autograd on when ``uv`` or ``p`` need gradients. Its value is the
        solution's, since the residual is ~0. Its gradients are the implicit function's. Mei's unprojection
        shares it.
        """
        if not (torch.is_grad_enabled() and (uv.requires_grad or p.requires_grad)):
            return x, y
        xn = (uv[..., 0] - p[2]) / p[0]
        yn = (uv[..., 1] - p[3]) / p[1]
        fxd, fyd = cls.distort(p, x, y)
        ex, ey = fxd - xn, fyd - yn
        a, b, c, d = (t.detach() for t in cls._jacobian(p.detach(), x, y))
        det = a * d - b * c
        det = torch.where(det.abs() > TINY, det, torch.ones_like(det))
        return x - (d * ex - b * ey) / det, y - (a * ey - c * ex) / det

    @classmethod
    def unproject(cls, p: Tensor, uv: Tensor) -> tuple[Tensor, Tensor]:
        """``(..., 2) -> (..., 3), (...)``. Newton on the 2-D map, run in float64.

        Converged means the reprojection error is <= 1e-9 px; the solution must also lie inside the
        radial fold. A final differentiable Newton step gives implicit-function gradients.
        """
        fx, fy, cx, cy = p[0], p[1], p[2], p[3]
        work = newton_dtype(uv.dtype)
        pd = p.detach().to(work)
        xd = ((uv[..., 0] - cx) / fx).detach().to(work)
        yd = ((uv[..., 1] - cy) / fy).detach().to(work)
        with torch.no_grad():
            shape = xd.shape
            parts = [cls._solve_checked(pd, a, b) for a, b in zip(xd.reshape(-1).split(CHUNK),
                                                                   yd.reshape(-1).split(CHUNK), strict=True)]
            x = torch.cat([q[0] for q in parts]).reshape(shape)
            y = torch.cat([q[1] for q in parts]).reshape(shape)
            converged = torch.cat([q[2] for q in parts]).reshape(shape)
        x, y = cls.implicit_step(p, uv, x.to(uv.dtype), y.to(uv.dtype))
        x = torch.where(converged, x, torch.zeros_like(x))
        y = torch.where(converged, y, torch.zeros_like(y))
        inv = torch.rsqrt(x * x + y * y + 1)
        return torch.stack([x * inv, y * inv, inv], -1), converged

    @classmethod
    def stored_rays(cls, p: Tensor, uv: Tensor, guess: Tensor | None = None) -> tuple[Tensor, Tensor, Tensor]:
        """The contract's ``stored_rays``, fused: ``(..., 2) -> (..., 3) float32, (...), (...)``.

        The stored ray is widened to float64. It goes back through the distortion residual, not a full
        ``project``. The residual is projection minus pixel, in normalised units. A ray is valid when it lies
        inside the projection domain: the radial fold, with a positive Jacobian determinant. It must also
        project back within float32's tolerance, 1e-3 px. Float32 rounding of a ray is ~4e-5 px at KITTI's
        focal length. A ``guess`` is a coarser table upsampled, within ~0.03 px at 1392×512. From it, one
        Newton step with a float64 residual takes the solution to ~1e-6 px, far below that rounding. The
        stored round trip certifies it. Pixels above ``POLISHED`` times the focal length get a second step.
        Those still above it are solved in full.
        """
        fx, fy, cx, cy = (float(t) for t in p[:4])
        pd = p.detach().to(torch.float64)
        shape = uv.shape[:-1]
        xd = ((uv[..., 0].detach().to(torch.float64) - cx) / fx).reshape(-1)
        yd = ((uv[..., 1].detach().to(torch.float64) - cy) / fy).reshape(-1)
        inits: list = [None] * len(xd.split(CHUNK))
        if guess is not None:
            g = guess.detach().to(torch.float64)
            gx, gy = (g[..., 0] / g[..., 2]).reshape(-1), (g[..., 1] / g[..., 2]).reshape(-1)
            inits = list(zip(gx.split(CHUNK), gy.split(CHUNK), strict=True))
        tol2 = CONVERGED_PX[torch.float32] ** 2
        polished2 = (POLISHED * max(fx, fy)) ** 2
        n = xd.numel()
        rays = torch.empty(n, 3, dtype=torch.float32)
        valid = torch.empty(n, dtype=torch.bool)
        err2 = torch.empty(n, dtype=torch.float64)
        with torch.no_grad():
            for k, (a, b, init) in enumerate(zip(xd.split(CHUNK), yd.split(CHUNK), inits, strict=True)):
                if init is None:
                    r32, ok, e2 = cls._stored(pd, *cls._solve(pd, a, b)[:2], a, b)
                else:
                    x, y = cls._polish(pd, a, b, *init)
                    r32, ok, e2 = cls._stored(pd, x, y, a, b)
                    # not certified by one step: a second step there, then a full solve
                    for full in (False, True):
                        idx = (~(ok & (e2 <= polished2))).nonzero().squeeze(1)
                        if not idx.numel():
                            break
                        ai, bi = a[idx], b[idx]
                        xi, yi = cls._solve(pd, ai, bi)[:2] if full else cls._polish(pd, ai, bi, x[idx], y[idx])
                        x[idx], y[idx] = xi, yi
                        r32[idx], ok[idx], e2[idx] = cls._stored(pd, xi, yi, ai, bi)
                sl = slice(k * CHUNK, k * CHUNK + a.numel())
                rays[sl] = r32
                torch.logical_and(ok, e2 <= tol2, out=valid[sl])
                err2[sl] = e2
        return rays.reshape(*shape, 3), valid.reshape(shape), err2.reshape(shape)

    @classmethod
    def _polish(cls, p: Tensor, xd: Tensor, yd: Tensor, x: Tensor, y: Tensor) -> tuple[Tensor, Tensor]:
        """One Newton step from a close start ``(x, y)``: float64 residual, float32 Jacobian. ``(N,)``."""
        ex, ey = _residual(p, x, y, xd, yd)
        dx, dy = cls._newton_delta(p, x.to(torch.float32), y.to(torch.float32), ex, ey)
        return x - dx, y - dy

    @classmethod
    def _stored(cls, p: Tensor, x: Tensor, y: Tensor, xd: Tensor, yd: Tensor) -> tuple[Tensor, Tensor, Tensor]:
        """Undistorted ``(x, y)`` ``(N,)`` -> float32 unit rays ``(N, 3)``, in-domain ``(N,)``, round trip ``(N,)``.

        The squared round trip is in px², of the stored rays against the pixels ``(xd, yd)``.
        """
        inv = torch.rsqrt(x * x + y * y + 1)
        x32, y32, z32 = (x * inv).to(torch.float32), (y * inv).to(torch.float32), inv.to(torch.float32)
        z64 = z32.to(torch.float64)
        xs, ys = x32.to(torch.float64).div_(z64), y32.to(torch.float64).div_(z64)
        ex, ey = _residual(p, xs, ys, xd, yd)
        # NaN and inf fail the callers' round-trip test (e2 <= tol), so they need no test here
        ok = cls._in_domain(p, xs, ys)
        e2 = ex.mul_(float(p[0])).square_().add_(ey.mul_(float(p[1])).square_())
        r32 = torch.stack([x32, y32, z32], -1)
        return r32, ok, e2

    @classmethod
    def _solve_checked(cls, p: Tensor, xd: Tensor, yd: Tensor) -> tuple[Tensor, Tensor, Tensor]:
        """``_solve`` plus the convergence and domain tests: ``(x, y, converged)``, each ``(N,)``."""
        x, y, err = cls._solve(p, xd, yd)
        converged = torch.isfinite(err) & (err <= CONVERGED_PX[torch.float64])
        return x, y, converged & cls._in_domain(p, x, y)

    @classmethod
    def _in_domain(cls, p: Tensor, x: Tensor, y: Tensor) -> Tensor:
        """Normalised undistorted ``(x, y)``, each ``(...)``, inside the radial fold: ``(...)``.

        The Jacobian determinant must be positive there.
        The tangential terms bend the 2-D fold away from the radial one.
        """
        a, b, c, d = cls._jacobian(p, x, y)
        return ((x * x + y * y) < cls.max_r2(p)) & (a * d - b * c > 0)

    @classmethod
    def _solve(cls, p: Tensor, xd: Tensor, yd: Tensor) -> tuple[Tensor, Tensor, Tensor]:
        """Newton on the 2-D map: float32 iterations to float32 precision, then a float64 polish.

        Returns undistorted ``(x, y)`` and the final reprojection error in pixels, the max over u and v.
        Float32 arithmetic is ~5× faster per element on CPU. In the float64 polish only the residual is
        float64. A float32 Jacobian still contracts the error by ~1e-7 per step.
        """
        fx, fy, _, _, k1, k2, p1, p2, k3 = (float(t) for t in p)
        fmax = max(fx, fy)
        rd2 = xd * xd + yd * yd
        rad0 = 1 + rd2 * (k1 + rd2 * (k2 + rd2 * k3))
        rad0 = torch.where(rad0 > 0.1, rad0, torch.ones_like(rad0))
        x, y = xd / rad0, yd / rad0
        low = torch.float32 if xd.dtype == torch.float64 else xd.dtype
        x32, y32, xd32, yd32 = x.to(low), y.to(low), xd.to(low), yd.to(low)
        if low != xd.dtype:
            for _ in range(30):
                ex, ey = _residual(p, x32, y32, xd32, yd32)
                x32, y32 = cls._newton_update(p, x32, y32, ex, ey, damp=True)
                # float32 rounding is ~1e-4 px here: stop once the step was taken from 2e-3 px
                if float(torch.maximum(ex.abs(), ey.abs()).max()) * fmax <= 2e-3:
                    break
            good = torch.isfinite(x32) & torch.isfinite(y32)
            x = torch.where(good, x32.to(xd.dtype), x)
            y = torch.where(good, y32.to(xd.dtype), y)
        tol = CONVERGED_PX[torch.float64]
        for i in range(50):
            ex, ey = _residual(p, x, y, xd, yd)
            err = torch.maximum(ex.abs().mul_(fx), ey.abs().mul_(fy))
            worst = float(err.max()) if err.numel() else 0.0
            if worst <= 1e-2 * tol or (i > 0 and worst <= tol) or (not math.isfinite(worst) and i > 8):
                break
            if i < 2:  # float32 Jacobian, float64 residual
                dx, dy = cls._newton_delta(p, x.to(low), y.to(low), ex, ey)
                x, y = x - dx, y - dy
            else:
                x, y = cls._newton_update(p, x, y, ex, ey, damp=True)
        return x, y, err

    @classmethod
    def _newton_delta(cls, p: Tensor, x: Tensor, y: Tensor, ex: Tensor, ey: Tensor) -> tuple[Tensor, Tensor]:
        """``J⁻¹·(ex, ey)`` with J evaluated at ``(x, y)``."""
        a, b, c, d = cls._jacobian(p, x, y)
        det = a * d - b * c
        det = torch.where(det.abs() > TINY, det, torch.full_like(det, TINY))
        return (d * ex - b * ey) / det, (a * ey - c * ex) / det

    @classmethod
    def _newton_update(
        cls, p: Tensor, x: Tensor, y: Tensor, ex: Tensor, ey: Tensor, damp: bool
    ) -> tuple[Tensor, Tensor]:
        """One Newton step on the residual ``(ex, ey)``. Damped steps never cross the radial fold."""
        dx, dy = cls._newton_delta(p, x, y, ex, ey)
        if damp:
            n = torch.sqrt(dx * dx + dy * dy)
            lim = 0.5 * torch.clamp(torch.sqrt(x * x + y * y), min=0.05)
            sc = torch.where(n > lim, lim / torch.clamp(n, min=TINY), torch.ones_like(n))
            dx, dy = sc * dx, sc * dy
        return x - dx, y - dy

    @classmethod
    def _jacobian(cls, p: Tensor, x: Tensor, y: Tensor) -> tuple[Tensor, Tensor, Tensor, Tensor]:
        """``∂(x_d, y_d)/∂(x, y)`` as ``(a, b, c, d) = (∂xd/∂x, ∂xd/∂y, ∂yd/∂x, ∂yd/∂y)``, for a constant p."""
        _, _, _, _, k1, k2, p1, p2, k3 = (float(t) for t in p)
        x2, y2, xy = x * x, y * y, x * y
        r2 = x2 + y2
        rad = (k3 * r2).add_(k2).mul_(r2).add_(k1).mul_(r2).add_(1.0)
        drad = (3 * k3 * r2).add_(2 * k2).mul_(r2).add_(k1).mul_(2.0)  # 2·d rad / d r2
        a = (x2 * drad).add_(rad).add_(y, alpha=2 * p1).add_(x, alpha=6 * p2)
        b = (xy * drad).add_(x, alpha=2 * p1).add_(y, alpha=2 * p2)
        d = (y2 * drad).add_(rad).add_(y, alpha=6 * p1).add_(x, alpha=2 * p2)
        return a, b, b, d
