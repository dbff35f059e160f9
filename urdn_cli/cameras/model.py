"""The contract every camera model implements, and the maths the radial models share.

A model is a stateless class whose class methods work on torch tensors. Parameters travel as a 1-D
tensor ``p`` of shape ``(P,)``, in the model's canonical order. So autograd can reach them: calibration
fitting differentiates with respect to ``p``.

Conventions, as in docs/design.md: the OpenCV camera frame, with x right, y down and z forward. A
pixel is ``(u, v)``, with the centre of the top-left pixel at ``(0, 0)``. θ is the angle between the
ray and +z.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import ClassVar

import numpy as np
import torch

Tensor = torch.Tensor

# Newton's convergence test, in pixels, by working dtype.
CONVERGED_PX = {torch.float64: 1e-9, torch.float32: 1e-3}
TINY = 1e-12
#: (su, ou, sv, ov): an output map (u, v) -> (su·u + ou, sv·v + ov)
Affine = tuple[float, float, float, float]
IDENTITY: Affine = (1.0, 0.0, 1.0, 0.0)
#: (uv, valid, vjp) of ``CameraModel.project_vjp``
ProjectVJP = tuple[torch.Tensor, torch.Tensor, Callable[[torch.Tensor, torch.Tensor], tuple[torch.Tensor, ...]]]
_MAX_THETA: dict[tuple, float] = {}


def newton_dtype(dtype: torch.dtype) -> torch.dtype:
    """Iterative inverses run in float64 where the device has it, and return the input's dtype."""
    return torch.float64 if dtype in (torch.float32, torch.float64, torch.float16, torch.bfloat16) else dtype


def safe_norm(x: Tensor, dim: int = -1, eps: float = TINY) -> Tensor:
    """Euclidean norm with a finite gradient at zero. ``(..., n) -> (...)``."""
    sq = (x * x).sum(dim)
    return torch.sqrt(torch.where(sq > eps * eps, sq, torch.full_like(sq, eps * eps)))


def normalize(x: Tensor) -> Tensor:
    """Unit vectors along the last axis, finite for zero input. ``(..., 3) -> (..., 3)``."""
    return x / safe_norm(x).unsqueeze(-1)


class CameraModel:
    """Base class of the nine lens models.

    Subclasses set ``name``, ``params``, ``aliases`` and implement ``project`` and ``unproject``.
    """

    name: ClassVar[str]
    params: ClassVar[tuple[str, ...]]
    aliases: ClassVar[tuple[str, ...]] = ()
    #: True when the model maps rays past 90° (fisheye models); a narrow one only holds θ < 90°
    wide: ClassVar[bool] = False
    #: fitting bounds (lo, hi) by parameter name, beyond fx, fy >= 1e-3 (see ``param_bounds``)
    limits: ClassVar[dict[str, tuple[float, float]]] = {}
    #: True when ``stored_rays`` starts from its ``guess`` (lookup tables then bake coarse to fine)
    uses_guess: ClassVar[bool] = False

    # ----- contract -----
    @classmethod
    def project(cls, p: Tensor, points: Tensor) -> tuple[Tensor, Tensor]:
        """3-D points ``(..., 3)`` in the camera frame -> pixels ``(..., 2)`` and valid ``(...)``."""
        raise NotImplementedError

    @classmethod
    def unproject(cls, p: Tensor, uv: Tensor) -> tuple[Tensor, Tensor]:
        """Pixels ``(..., 2)`` -> unit rays ``(..., 3)`` and valid ``(...)``."""
        raise NotImplementedError

    @classmethod
    def max_theta(cls, p: Tensor) -> float:
        """The largest incidence angle inside the model's domain, in radians. It is a supremum."""
        raise NotImplementedError

    @classmethod
    def project_vjp(cls, p: Tensor, points: Tensor, affine: Affine = IDENTITY) -> ProjectVJP | None:
        """``project`` with a hand-written vector-Jacobian product, for a constant ``p`` and no autograd.

        ``points`` ``(..., 3)`` -> ``(uv, valid, vjp)``. ``uv`` is ``(..., 2)``, mapped by
        ``affine = (su, ou, sv, ov)`` to ``(su·u + ou, sv·v + ov)``. So a caller gets grid_sample
        coordinates in the same pass. ``uv`` equals ``project``'s where valid and is finite elsewhere.
        ``valid`` ``(...)`` is ``project``'s. ``vjp(gu, gv)`` maps gradients ``(...)`` on the two output
        planes to ``(gX, gY, gZ)``, each ``(...)``, zero where invalid. None when a model has none. Callers
        then differentiate ``project``. Training's warp uses it: one fused backward instead of autograd
        through some thirty small ops.
        """
        return None

    @classmethod
    def has_project_vjp(cls) -> bool:
        """Whether this model overrides ``project_vjp``."""
        return cls.project_vjp.__func__ is not CameraModel.project_vjp.__func__

    @classmethod
    def stored_rays(cls, p: Tensor, uv: Tensor, guess: Tensor | None = None) -> tuple[Tensor, Tensor, Tensor]:
        """Float64 pixels ``(..., 2)`` -> rays stored as float32 ``(..., 3)``, valid ``(...)`` and round trip ``(...)``.

        The round trip is squared, in px². It is each stored ray, widened to float64 and projected back. A
        ray is valid when the model unprojects the pixel and projects the stored ray back inside its
        domain. ``guess`` ``(..., 3)`` holds rays near the answer that an iterative model may start from,
        such as an upsampled coarser table. The result does not depend on it beyond the solver's tolerance.
        This default is unproject, round to float32, project. Models may fuse it.
        """
        rays, valid = cls.unproject(p, uv)
        stored = rays.to(torch.float32)
        back, ok = cls.project(p, stored.to(uv.dtype))
        d = back - uv
        return stored, valid & ok, d[..., 0] * d[..., 0] + d[..., 1] * d[..., 1]

    # ----- fitting (calib/fit.py): the smooth objective, its bounds and its starts -----
    @classmethod
    def unmasked_project(cls, p: Tensor, points: Tensor) -> Tensor:
        """The projection formula without its domain mask, smooth in ``p``: points ``(N, 3)`` -> pixels ``(N, 2)``.

        ``p`` is ``(P,)``, or ``(P, N)`` with one parameter column per point. The fit takes its Jacobian that
        way. It equals ``project`` inside the domain.
        """
        raise NotImplementedError

    @classmethod
    def param_bounds(cls) -> tuple[np.ndarray, np.ndarray]:
        """Lower and upper bounds ``(P,)`` that keep fitted parameters inside ``validate``."""
        lo = np.full(len(cls.params), -np.inf)
        hi = np.full(len(cls.params), np.inf)
        for i, n in enumerate(cls.params):
            if n in ("fx", "fy"):
                lo[i] = 1e-3
            if n in cls.limits:
                lo[i], hi[i] = cls.limits[n]
        return lo, hi

    @classmethod
    def guesses(cls, f: tuple[float, float], c: tuple[float, float], rays: np.ndarray,
                uv: np.ndarray) -> list[list[float]]:
        """Starting parameter vectors, in canonical order, for a fit to unit rays ``(N, 3)`` seen at pixels ``(N, 2)``.

        ``f = (fx, fy)`` is near the axis, in pixels per radian. ``c`` is ``(cx, cy)``.
        """
        raise NotImplementedError

    @classmethod
    def initial_guesses(cls, f: tuple[float, float], c: tuple[float, float], rays: np.ndarray,
                        uv: np.ndarray) -> list[np.ndarray]:
        """``guesses`` as float64 ``(P,)`` arrays moved just inside ``param_bounds``."""
        lo, hi = cls.param_bounds()
        lo = np.array([v + 1e-9 * (abs(v) + 1) if math.isfinite(v) else v for v in lo])
        hi = np.array([v - 1e-9 * (abs(v) + 1) if math.isfinite(v) else v for v in hi])
        return [np.clip(np.asarray(s, dtype=np.float64), lo, hi) for s in cls.guesses(f, c, rays, uv)]

    # ----- parameter handling -----
    @classmethod
    def validate(cls, values: dict[str, float]) -> None:
        """Raise ValueError naming the parameter and the model for a bad value."""
        for k in cls.params:
            v = values[k]
            if not math.isfinite(v):
                raise ValueError(f"{cls.name}: parameter {k} must be finite, got {v}")
        for k in ("fx", "fy"):
            if k in values and values[k] <= 0:
                raise ValueError(f"{cls.name}: parameter {k} must be > 0, got {values[k]}")

    @classmethod
    def scale_params(cls, values: dict[str, float], sx: float, sy: float) -> dict[str, float]:
        """Parameters of the same lens after resizing by ``(sx, sy)``, by the pixel-centre rule of docs/design.md."""
        out = dict(values)
        out["fx"] = values["fx"] * sx
        out["fy"] = values["fy"] * sy
        out["cx"] = (values["cx"] + 0.5) * sx - 0.5
        out["cy"] = (values["cy"] + 0.5) * sy - 0.5
        return out


class RadialModel(CameraModel):
    """Models with ``u = cx + fx·r(θ)·cos φ`` and ``v = cy + fy·r(θ)·sin φ``, r radially symmetric.

    Subclasses implement ``radius(p, theta)``, and optionally a closed-form ``theta_of_radius``.
    Otherwise the inverse is Newton on θ, with a bisection safeguard and a convergence test.
    """

    @classmethod
    def focal(cls, p: Tensor) -> tuple[Tensor, Tensor, Tensor, Tensor]:
        """``(fx, fy, cx, cy)`` as 0-d tensors."""
        return p[0], p[1], p[2], p[3]

    @classmethod
    def radius(cls, p: Tensor, theta: Tensor) -> Tensor:
        """r(θ) in units of the focal length; in pixels for ``polynomial``. Shape preserved."""
        raise NotImplementedError

    @classmethod
    def radius_derivative(cls, p: Tensor, theta: Tensor) -> Tensor:
        """dr/dθ, by autograd unless a subclass gives it in closed form. Shape preserved."""
        with torch.enable_grad():
            t = theta.detach().requires_grad_(True)
            (g,) = torch.autograd.grad(cls.radius(p.detach(), t).sum(), t)
        return g

    @classmethod
    def radius_and_derivative(cls, p: Tensor, theta: Tensor) -> tuple[Tensor, Tensor]:
        """``(r(θ), dr/dθ)``, fresh tensors of θ's shape. Models may share work between the two."""
        return cls.radius(p, theta), cls.radius_derivative(p, theta)

    @classmethod
    def theta_of_radius(cls, p: Tensor, r: Tensor) -> tuple[Tensor, Tensor] | None:
        """Closed-form θ(r) and valid, or None to use Newton."""
        return None

    @classmethod
    def max_theta(cls, p: Tensor) -> float:
        return cached_fold_theta(cls, p, math.pi)

    @classmethod
    def max_radius(cls, p: Tensor) -> float:
        """r at ``max_theta``; inf when r grows without bound."""
        t = cls.max_theta(p)
        with torch.no_grad():
            r = float(cls.radius(p.detach().double(), torch.tensor(t, dtype=torch.float64)))
        return r if math.isfinite(r) else math.inf

    @classmethod
    def project(cls, p: Tensor, points: Tensor) -> tuple[Tensor, Tensor]:
        fx, fy, cx, cy = cls.focal(p)
        x, y, z = points[..., 0], points[..., 1], points[..., 2]
        rho = safe_norm(points[..., :2])
        theta = torch.atan2(rho, z)
        tmax = cls.max_theta(p)
        valid = (theta < tmax) & (safe_norm(points) > TINY)
        # keep the radius finite outside the domain
        theta_c = torch.where(valid, theta, torch.zeros_like(theta))
        r = cls.radius(p, theta_c)
        s = r / rho
        u = cx + fx * s * x
        v = cy + fy * s * y
        return torch.stack([u, v], -1), valid

    @classmethod
    def unmasked_project(cls, p: Tensor, points: Tensor) -> Tensor:
        fx, fy, cx, cy = cls.focal(p)
        rho = safe_norm(points[:, :2])
        s = cls.radius(p, torch.atan2(rho, points[:, 2])) / rho
        return torch.stack([cx + fx * s * points[:, 0], cy + fy * s * points[:, 1]], -1)

    @classmethod
    def project_vjp(cls, p: Tensor, points: Tensor, affine: Affine = IDENTITY) -> ProjectVJP:
        """The closed form through r(θ) and r′(θ).

        With ``ρ = √(x² + y²)``, ``n² = ρ² + z²`` and ``s = r/ρ``: ``u = cx + fx·s·x``. ``∂s/∂x = x·k`` and
        ``∂s/∂y = y·k``, with ``k = (r′·z/n² − s)/ρ²``. ``∂s/∂z = −r′/n²``.
        """
        with torch.no_grad():
            fx, fy, cx, cy = (float(t) for t in cls.focal(p))
            x, y, z = points[..., 0], points[..., 1], points[..., 2]
            rho2 = torch.addcmul(x * x, y, y)
            n2 = torch.addcmul(rho2, z, z)
            rho2.clamp_(min=TINY * TINY)
            rho = torch.sqrt(rho2)
            theta = torch.atan2(rho, z)
            valid = (theta < cls.max_theta(p)) & (n2 > TINY * TINY)
            n2.clamp_(min=TINY * TINY)
            theta.masked_fill_(~valid, 0.0)  # keeps r(θ) finite; s = 0 there, so uv = (cx, cy)
            r, dr = cls.radius_and_derivative(p, theta)
            s = r.div_(rho)
            sz = dr.div_(n2).neg_()  # ∂s/∂z = −r′/n²
            k = torch.addcmul(s, sz, z).neg_().div_(rho2)  # (r′z/n² − s)/ρ², finite (ρ² ≥ 1e-24)
            uv, mu, mv = scaled_radial_uv(x, y, s, valid, (fx, fy, cx, cy), affine)

        def vjp(gu: Tensor, gv: Tensor) -> tuple[Tensor, Tensor, Tensor]:
            gu, gv = gu * mu, gv * mv  # zero where invalid
            w = torch.mul(x, gu).addcmul_(y, gv)  # x·gu + y·gv
            kw = k * w
            return torch.addcmul(s * gu, x, kw), torch.addcmul(s * gv, y, kw), w.mul_(sz)

        return uv, valid, vjp

    @classmethod
    def normalised(cls, p: Tensor, uv: Tensor) -> tuple[Tensor, Tensor]:
        """Pixels ``(..., 2)`` -> ``(mx, my)``, each ``(...)``: offsets from the principal point in focal units."""
        fx, fy, cx, cy = cls.focal(p)
        return (uv[..., 0] - cx) / fx, (uv[..., 1] - cy) / fy

    @classmethod
    def unproject(cls, p: Tensor, uv: Tensor) -> tuple[Tensor, Tensor]:
        fx, fy, _, _ = cls.focal(p)
        mx, my = cls.normalised(p, uv)
        r = safe_norm(torch.stack([mx, my], -1))
        closed = cls.theta_of_radius(p, r)
        if closed is not None:
            theta, valid = closed
        else:
            theta, valid = solve_theta(cls, p, r, pixel_scale=torch.minimum(fx, fy))
        st, ct = torch.sin(theta), torch.cos(theta)
        ray = torch.stack([st * mx / r, st * my / r, ct], -1)
        # exactly at the principal point the azimuth is undefined: the ray is the optical axis
        axis = torch.zeros_like(ray)
        axis[..., 2] = 1.0
        ray = torch.where((r > TINY).unsqueeze(-1), ray, axis)
        ray = torch.where(valid.unsqueeze(-1), ray, axis)
        return ray, valid


def incidence(rays: np.ndarray) -> np.ndarray:
    """θ ``(N,)``, the angle of each ray ``(N, 3)`` to +z."""
    return np.arctan2(np.hypot(rays[:, 0], rays[:, 1]), rays[:, 2])


def focal_radius(uv: np.ndarray, f: tuple[float, float], c: tuple[float, float]) -> np.ndarray:
    """Distance ``(N,)`` of pixels ``(N, 2)`` from ``c`` in focal units: x by fx, y by fy."""
    return np.hypot((uv[:, 0] - c[0]) / f[0], (uv[:, 1] - c[1]) / f[1])


def lstsq(basis: np.ndarray, target: np.ndarray) -> np.ndarray:
    """Coefficients ``(K,)`` of the linear least-squares fit ``basis (N, K) @ k ≈ target (N,)``."""
    k, *_ = np.linalg.lstsq(basis, target, rcond=None)
    return k


def scaled_radial_uv(x: Tensor, y: Tensor, s: Tensor, valid: Tensor, focal: tuple[float, float, float, float],
                     affine: Affine) -> tuple[Tensor, Tensor, Tensor]:
    """``u = cx + fx·s·x`` and ``v = cy + fy·s·y`` through ``affine``, written straight into one ``(..., 2)`` tensor.

    It also gives the gradient factors ``su·fx`` and ``sv·fy``, each ``(...)``, zero where invalid. They
    serve a ``project_vjp`` whose outputs are ``s·x`` and ``s·y``.
    """
    fx, fy, cx, cy = focal
    su, ou, sv, ov = affine
    uv = x.new_empty(*x.shape, 2)
    torch.addcmul(x.new_tensor(su * cx + ou), x, s, value=su * fx, out=uv[..., 0])
    torch.addcmul(x.new_tensor(sv * cy + ov), y, s, value=sv * fy, out=uv[..., 1])
    return uv, valid.to(x.dtype).mul_(su * fx), valid.to(x.dtype).mul_(sv * fy)


def cached_fold_theta(cls: type[CameraModel], p: Tensor, upper: float) -> float:
    """``fold_theta`` of ``cls.radius`` for parameters ``p``, cached per model and parameters."""
    key = (cls.name, tuple(p.detach().double().cpu().tolist()))
    if key not in _MAX_THETA:
        if len(_MAX_THETA) > 4096:
            _MAX_THETA.clear()
        pd = p.detach().double().cpu()
        _MAX_THETA[key] = fold_theta(lambda t: cls.radius(pd, t), upper)
    return _MAX_THETA[key]


def fold_theta(radius, upper: float, samples: int = 4097) -> float:
    """The first θ in ``(0, upper]`` where r(θ) stops growing, or stops being finite and positive.

    ``radius`` maps a float64 tensor of θ to r(θ). Bisection refines it to ~1e-15 rad.
    """
    with torch.no_grad():
        t = torch.linspace(0.0, upper, samples, dtype=torch.float64)
        r = radius(t)
        ok = torch.isfinite(r) & (r >= 0)
        grows = torch.ones_like(ok)
        grows[1:] = (r[1:] > r[:-1]) & ok[1:] & ok[:-1]
        bad = torch.nonzero(~grows[1:]).flatten()
        if len(bad) == 0:
            return upper
        i = int(bad[0]) + 1  # first sample index where the step into it does not grow
        lo, hi = float(t[max(i - 2, 0)]), float(t[i])

        def slope_ok(a: float) -> bool:
            h = 1e-7
            ta = torch.tensor([a - h, a], dtype=torch.float64)
            ra = radius(ta)
            return bool(torch.isfinite(ra).all() and ra[1] > ra[0] and ra[1] >= 0)

        for _ in range(80):
            mid = 0.5 * (lo + hi)
            if slope_ok(mid):
                lo = mid
            else:
                hi = mid
        return lo


def solve_theta(cls: type[RadialModel], p: Tensor, r: Tensor, pixel_scale: Tensor) -> tuple[Tensor, Tensor]:
    """Solve ``r(θ) = r`` for θ in ``[0, max_theta)`` by safeguarded Newton. ``(...) -> (...), (...)``.

    It runs in float64 without autograd until every pixel's step is at machine precision. Bisection
    takes over where Newton would leave the bracket. It then tests convergence: ``|r(θ) − r|·f <= 1e-9``
    px. A last Newton step, taken with autograd on, gives the implicit-function gradients for ``r`` and ``p``.
    """
    work = newton_dtype(r.dtype)
    tmax = cls.max_theta(p)
    pd = p.detach().to(work)
    rd = r.detach().to(work)
    with torch.no_grad():
        rmax = float(cls.radius(pd, torch.tensor(tmax, dtype=work, device=r.device)))
        inside = rd < rmax if math.isfinite(rmax) else torch.ones_like(rd, dtype=torch.bool)
        lo = torch.zeros_like(rd)
        hi = torch.full_like(rd, tmax)
        slope0 = float(cls.radius_derivative(pd, torch.zeros((), dtype=work, device=r.device)))
        th = torch.clamp(rd / max(slope0, TINY), 0.0, tmax * (1 - 1e-12))
        for _ in range(60):
            f = cls.radius(pd, th) - rd
            df = cls.radius_derivative(pd, th)
            lo = torch.where(f < 0, th, lo)
            hi = torch.where(f > 0, th, hi)
            nxt = th - f / torch.where(df.abs() > TINY, df, torch.full_like(df, TINY))
            out = (nxt <= lo) | (nxt >= hi) | ~torch.isfinite(nxt)
            nxt = torch.where(out, 0.5 * (lo + hi), nxt)
            done = bool(((nxt - th).abs() <= 4e-16 * torch.clamp(th.abs(), min=1.0)).all())
            th = nxt
            if done:
                break
        f = cls.radius(pd, th) - rd
        tol = CONVERGED_PX[torch.float64] / pixel_scale.detach().to(work)
        converged = (f.abs() <= tol) & inside
    th = th.to(r.dtype)
    if torch.is_grad_enabled() and (r.requires_grad or p.requires_grad):
        df = cls.radius_derivative(p.detach(), th)
        th = th - (cls.radius(p, th) - r) / torch.where(df.abs() > TINY, df, torch.ones_like(df))
    return th, converged
