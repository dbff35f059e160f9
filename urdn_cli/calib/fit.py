"""Fit one lens model to another, or to correspondences, by nonlinear least squares on pixels.

``convert(source, model)`` samples a grid of the source's pixels: ``nx × ny``, plus a denser border.
It unprojects each valid one to its ray X. It then finds the target parameters p that minimise
``Σ ‖Π_target(p, X) − uv‖²`` with ``scipy.optimize.least_squares``. The solver is trust region
reflective, with bounds where a model needs them. The Jacobian comes from torch autograd through the
model's own formulas, as ``solve.jac_t`` takes it. The fit runs from several model-specific starts: the model's
``initial_guesses``, inside its ``param_bounds``. The best one wins. Every parameter is fitted, the
principal point included. The image size is fixed.

Inside the solver the projection is the model's formula without its domain mask, its
``unmasked_project``. So the objective is smooth. Afterwards the fitted ``Camera`` is evaluated with
its real ``project``:

- ``coverage`` is the fraction of the source's valid grid pixels whose ray the fitted camera can
  project at all;
- rms, p99 and max are over those pixels. All are on the regular grid, which samples the image area
  uniformly;
- ``border_max_px`` is the largest residual on the image border. The border is sampled at ``border``×
  the grid density. A fit is usually worst there.

A source may itself have been converted from another model, its ``fit.origin``. The report then
also gives the result's residuals against that original, ``origin_rms_px`` and ``origin_max_px``.
They are not only against the intermediate. A rectilinear or Brown-Conrady target can only hold rays
in front of the camera, θ < 90°. It is fitted there, and its coverage says what it lost.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
import torch

from ..cameras import MODELS, Camera, canonical
from ..cameras.model import incidence


def sample_grid(camera: Camera, nx: int = 100, ny: int | None = None, border: int = 4,
                with_regular: bool = False):
    """Pixels ``(N, 2)`` of a grid, and each one's valid flag ``(N,)``: whether the source unprojects it.

    The grid is ``nx × ny`` cell centres over the whole image. The image border follows, at ``border``×
    the grid density: its outermost pixel centres. With ``with_regular``, a mask ``(N,)`` of the regular
    grid's pixels comes too. They sample the image area uniformly, so coverage is measured on them. The
    border points would bias it.
    """
    w, h = camera.width, camera.height
    ny = ny or max(int(round(nx * h / w)), 2)
    us, vs = (np.arange(nx) + 0.5) * w / nx - 0.5, (np.arange(ny) + 0.5) * h / ny - 0.5
    g = np.stack(np.meshgrid(us, vs), -1).reshape(-1, 2)
    bu, bv = np.linspace(0, w - 1, nx * border), np.linspace(0, h - 1, ny * border)
    edge = np.concatenate([
        np.stack([bu, np.zeros_like(bu)], -1), np.stack([bu, np.full_like(bu, h - 1)], -1),
        np.stack([np.zeros_like(bv), bv], -1), np.stack([np.full_like(bv, w - 1), bv], -1),
    ])
    uv = np.concatenate([g, np.unique(edge, axis=0)])
    _, ok = camera.unproject(uv)
    if with_regular:
        return uv, ok, np.arange(len(uv)) < len(g)
    return uv, ok


@dataclass
class FitResult:
    """A fitted camera and its residual report over the grid or the correspondences."""

    camera: Camera
    rms_px: float
    p99_px: float
    max_px: float
    coverage: float
    n_points: int
    uv: np.ndarray = field(repr=False)        # (N, 2) the pixels the report is over
    residual_px: np.ndarray = field(repr=False)  # (N,) ‖Π(X) − uv‖, NaN where the target cannot project
    starts: list[dict] = field(default_factory=list, repr=False)
    #: largest residual on the dense image border (NaN for correspondences, which have none)
    border_max_px: float = math.nan
    #: residuals against the source's own origin ({model, rms_px, max_px, border_max_px}) or None
    origin: dict | None = None

    def report(self) -> dict:
        out = {"model": self.camera.model, "rms_px": self.rms_px, "p99_px": self.p99_px,
               "max_px": self.max_px, "border_max_px": self.border_max_px, "coverage": self.coverage,
               "n_points": self.n_points}
        if self.origin is not None:
            out.update({f"origin_{k}": v for k, v in self.origin.items()})
        return out


def residuals(camera: Camera, rays: np.ndarray, uv: np.ndarray) -> np.ndarray:
    """``‖camera.project(rays) − uv‖`` ``(N,)`` in pixels, NaN where ``camera`` cannot project the ray."""
    proj, ok = camera.project(np.asarray(rays, dtype=np.float64))
    r = np.linalg.norm(proj - uv, axis=-1)
    return np.where(ok, r, np.nan)


def summarise(res: np.ndarray, area: np.ndarray | None = None) -> dict:
    """rms, p99 and max over the finite entries of ``res`` ``(N,)``, and coverage.

    Coverage is the finite fraction of the entries that ``area`` ``(N,)`` bool selects: the area-uniform
    ones. By default all are selected.
    """
    good = np.isfinite(res)
    area = np.ones(len(res), dtype=bool) if area is None else np.asarray(area, dtype=bool)
    cov = float(good[area].mean()) if area.any() else 0.0
    if not good.any():
        return {"rms_px": math.nan, "p99_px": math.nan, "max_px": math.nan, "coverage": cov}
    r = res[good]
    return {"rms_px": float(np.sqrt(np.mean(r * r))), "p99_px": float(np.percentile(r, 99)),
            "max_px": float(r.max()), "coverage": cov}


def solve(model: str, rays: np.ndarray, uv: np.ndarray, x0s: list[np.ndarray], loss: str = "linear",
          f_scale: float = 1.0, max_nfev: int = 200) -> tuple[np.ndarray, list[dict]]:
    """Least squares from each start. Returns the best parameters ``(P,)`` and a log per start."""
    from scipy.optimize import least_squares

    spec = MODELS[model]
    X = torch.from_numpy(np.ascontiguousarray(rays, dtype=np.float64))
    target = torch.from_numpy(np.ascontiguousarray(uv, dtype=np.float64))

    def fun_t(p: torch.Tensor) -> torch.Tensor:
        return (spec.unmasked_project(p, X) - target).reshape(-1)

    def jac_t(p: torch.Tensor) -> torch.Tensor:
        """``∂residual/∂p`` ``(2N, P)`` by two reverse passes.

        Each point gets its own copy of p, ``(P, N)``, and the model formulas broadcast over it. So
        ``∂Σu/∂p_copy`` is the per-point row. Forward mode through torch.autograd.functional or torch.func is
        ~100x slower here.
        """
        with torch.enable_grad():
            pe = p[:, None].expand(len(p), X.shape[0]).clone().requires_grad_(True)
            uv_ = spec.unmasked_project(pe, X)
            (gu,) = torch.autograd.grad(uv_[:, 0].sum(), pe, retain_graph=True)
            (gv,) = torch.autograd.grad(uv_[:, 1].sum(), pe)
        return torch.stack([gu.T, gv.T], 1).reshape(-1, len(p))

    def fun(p: np.ndarray) -> np.ndarray:
        with torch.no_grad():
            r = fun_t(torch.from_numpy(p)).numpy()
        return np.where(np.isfinite(r), r, 1e6)

    def jac(p: np.ndarray) -> np.ndarray:
        J = jac_t(torch.from_numpy(p)).numpy()
        return np.where(np.isfinite(J), J, 0.0)

    lo, hi = spec.param_bounds()

    def run(x0: np.ndarray, nfev: int):
        return least_squares(fun, x0, jac=jac, bounds=(lo, hi), method="trf", x_scale="jac", loss=loss,
                             f_scale=f_scale, max_nfev=nfev, xtol=1e-15, ftol=1e-15, gtol=1e-15)

    # every start for a few iterations, then the most promising ones to convergence
    scout, log = [], []
    for i, x0 in enumerate(x0s):
        try:
            sol = run(x0, 12)
        except ValueError as e:  # a start outside the model's finite region
            log.append({"start": i, "error": str(e)})
            continue
        scout.append((sol.cost, i, sol))
    if not scout:
        raise ValueError(f"every start of the {model} fit failed")
    scout.sort(key=lambda t: t[0])
    best = None
    for cost0, i, sol in scout[:2]:
        if sol.status == 0:  # stopped by the iteration limit: go on from there
            sol = run(sol.x, max_nfev)
        log.append({"start": i, "scout_cost": float(cost0), "cost": float(sol.cost), "nfev": int(sol.nfev),
                    "status": int(sol.status)})
        if best is None or sol.cost < best.cost:
            best = sol
    for cost0, i, _ in scout[2:]:
        log.append({"start": i, "scout_cost": float(cost0)})
    return best.x, log


def _make(model: str, x: np.ndarray, like: Camera | None, width: int, height: int, fit: dict) -> Camera:
    params = dict(zip(MODELS[model].params, (float(v) for v in x), strict=True))
    if like is None:
        return Camera(model, params, width, height, name="camera", fit=fit)
    return Camera(model, params, width, height, name=like.name, extrinsics=like.extrinsics,
                  source=like.source, fit=fit)


def _axis_focal(camera: Camera) -> tuple[float, float]:
    p = camera.params
    if camera.model == "polynomial":
        return p["k1"], p["k1"] * p["aspect_ratio"]
    return p["fx"], p["fy"]


def convert(source: Camera, model: str, nx: int = 100, ny: int | None = None, border: int = 4,
            max_nfev: int = 200, max_angle_deg: float | None = None) -> FitResult:
    """``source`` as a ``model`` camera of the same size, fitted over its grid. The result carries a ``fit`` block.

    A ``model`` equal to the source's returns the source unchanged: residual 0, coverage 1.
    ``max_angle_deg`` restricts the fit and the report to rays within that angle of the optical axis.
    That gives, e.g., the pinhole that best matches a fisheye's centre. Coverage stays relative to every
    valid source pixel, so it says how much of the image was given up.
    """
    model = canonical(model)
    if max_angle_deg is not None and not (math.isfinite(max_angle_deg) and 0 < max_angle_deg <= 180):
        raise ValueError(f"the maximum angle must be in (0, 180] degrees, got {max_angle_deg}")
    uv_all, ok, regular = sample_grid(source, nx, ny, border, with_regular=True)
    uv, regular = uv_all[ok], regular[ok]
    rays, _ = source.unproject(uv)
    if model == source.model:
        res = np.zeros(len(uv))
        return FitResult(source, 0.0, 0.0, 0.0, 1.0, len(uv), uv, res, border_max_px=0.0)
    use = np.ones(len(rays), dtype=bool) if MODELS[model].wide else rays[:, 2] > 1e-6
    inside = np.ones(len(rays), dtype=bool)
    if max_angle_deg is not None:
        inside = incidence(rays) < math.radians(max_angle_deg)
        use &= inside
    if use.sum() < 2 * len(MODELS[model].params):
        raise ValueError(f"the source has too few pixels that a {model} camera can hold")
    x0s = MODELS[model].initial_guesses(_axis_focal(source), (source.params["cx"], source.params["cy"]),
                                        rays[use], uv[use])
    x, log = solve(model, rays[use], uv[use], x0s, max_nfev=max_nfev)
    grid = [nx, ny or max(int(round(nx * source.height / source.width)), 2)]
    stats_fit = {"source_model": source.model, "grid": grid, "n_points": int(len(uv))}
    if max_angle_deg is not None:
        stats_fit["max_angle_deg"] = float(max_angle_deg)
    cam = _make(model, x, source, source.width, source.height, {})
    res = np.where(inside, residuals(cam, rays, uv), np.nan)
    s = summarise(res[regular])
    border_res = res[~regular]
    s["border_max_px"] = float(np.nanmax(border_res)) if np.isfinite(border_res).any() else math.nan
    origin_cam = origin_of(source)
    origin = None
    if origin_cam is not None:
        o_uv, o_ok, o_reg = sample_grid(origin_cam, nx, ny, border, with_regular=True)
        o_uv, o_reg = o_uv[o_ok], o_reg[o_ok]
        o_rays, _ = origin_cam.unproject(o_uv)
        o_res = residuals(cam, o_rays, o_uv)
        o = summarise(o_res[o_reg])
        ob = o_res[~o_reg]
        origin = {"model": origin_cam.model, "rms_px": o["rms_px"], "max_px": o["max_px"],
                  "border_max_px": float(np.nanmax(ob)) if np.isfinite(ob).any() else math.nan}
    fit = {**stats_fit, **s, "origin": _origin_block(source)}
    if origin is not None:
        fit.update({f"origin_{k}": v for k, v in origin.items() if k != "model"})
    cam = _make(model, x, source, source.width, source.height, fit)
    return FitResult(cam, s["rms_px"], s["p99_px"], s["max_px"], s["coverage"], len(uv), uv, res, log,
                     border_max_px=s["border_max_px"], origin=origin)


def _origin_block(source: Camera) -> dict:
    """The first camera of a conversion chain, as ``{model, params}``; the size is the chain's.

    It is the source's own ``fit.origin`` when the source was converted, else the source itself.
    """
    prev = (source.fit or {}).get("origin")
    if isinstance(prev, dict) and "model" in prev and isinstance(prev.get("params"), dict):
        return {"model": prev["model"], "params": dict(prev["params"])}
    return {"model": source.model, "params": dict(source.params)}


def origin_of(source: Camera) -> Camera | None:
    """The camera ``source`` was converted from, its ``fit.origin``.

    None when it was not converted, or when the block does not describe a valid camera of the same size.
    """
    prev = (source.fit or {}).get("origin")
    if not isinstance(prev, dict):
        return None
    try:
        cam = Camera(prev["model"], prev["params"], source.width, source.height, name=source.name)
    except (KeyError, TypeError, ValueError):
        return None
    return None if cam.model == source.model and cam.params == source.params else cam


def read_points(path) -> tuple[np.ndarray, np.ndarray]:
    """A correspondences CSV -> pixels ``(N, 2)`` and unit rays ``(N, 3)``. UserError on bad input.

    The header names u, v, x, y and z, in any order. Extra columns are ignored.
    """
    import csv
    from pathlib import Path

    from ..errors import UserError
    from ..inputs import read_text

    path = Path(path)
    try:
        text = read_text(path, "points file")
    except (OSError, UnicodeDecodeError) as e:
        raise UserError(f"cannot read points: {getattr(e, 'strerror', None) or e.__class__.__name__}", path) from None
    rows = list(csv.reader(line for line in text.splitlines() if line.strip() and not line.startswith("#")))
    if not rows:
        raise UserError("empty file: expected a CSV header u,v,x,y,z and rows", path)
    head = [h.strip().lower() for h in rows[0]]
    missing = [c for c in "uvxyz" if c not in head]
    if missing:
        raise UserError(f"missing column {missing[0]!r} (the header must name u, v, x, y, z)", path)
    idx = [head.index(c) for c in "uvxyz"]
    data = []
    for n, row in enumerate(rows[1:], 2):
        if len(row) != len(head):
            raise UserError(f"line {n}: expected {len(head)} values, got {len(row)}", path)
        try:
            vals = [float(row[i]) for i in idx]
        except ValueError:
            raise UserError(f"line {n}: not a number in {row!r}", path) from None
        if not all(math.isfinite(v) for v in vals):
            raise UserError(f"line {n}: values must be finite, got {row!r}", path)
        data.append(vals)
    if len(data) < 10:
        raise UserError(f"only {len(data)} correspondences; a fit needs at least 10", path)
    a = np.asarray(data)
    xyz = a[:, 2:]
    n = np.linalg.norm(xyz, axis=1)
    if np.any(n == 0):
        raise UserError(f"line {int(np.argmax(n == 0)) + 2}: the point (0, 0, 0) has no direction", path)
    return a[:, :2], xyz / n[:, None]


def fit_points(uv: np.ndarray, rays: np.ndarray, model: str, size: tuple[int, int], loss: str = "soft_l1",
               f_scale: float = 1.0, max_nfev: int = 300) -> FitResult:
    """A ``model`` camera of ``size`` ``(W, H)``, fitted to pixels ``(N, 2)`` and rays ``(N, 3)``.

    The loss is robust: ``soft_l1`` with a 1 px scale. The report is over every correspondence.
    """
    model = canonical(model)
    w, h = size
    uv = np.asarray(uv, dtype=np.float64)
    rays = np.asarray(rays, dtype=np.float64)
    rays = rays / np.linalg.norm(rays, axis=1, keepdims=True)
    use = np.ones(len(rays), dtype=bool) if MODELS[model].wide else rays[:, 2] > 1e-6
    c = ((w - 1) / 2, (h - 1) / 2)
    th = incidence(rays)
    rho = np.hypot(uv[:, 0] - c[0], uv[:, 1] - c[1])
    m = (th > 0.02) & use
    if m.sum() < 3:
        raise ValueError("the correspondences are all on the optical axis; nothing to fit")
    x0s = []
    for fr in (np.median(rho[m] / th[m]), np.median(rho[m & (th < 1.4)] / np.tan(th[m & (th < 1.4)]))
               if (m & (th < 1.4)).any() else np.median(rho[m] / th[m])):
        if np.isfinite(fr) and fr > 0:
            x0s += MODELS[model].initial_guesses((fr, fr), c, rays[use], uv[use])
    x, log = solve(model, rays[use], uv[use], x0s, loss=loss, f_scale=f_scale, max_nfev=max_nfev)
    cam = _make(model, x, None, w, h, {})
    res = residuals(cam, rays, uv)
    s = summarise(res)
    cam = _make(model, x, None, w, h, {"source_model": "points", "loss": loss, "n_points": int(len(uv)), **s})
    return FitResult(cam, s["rms_px"], s["p99_px"], s["max_px"], s["coverage"], len(uv), uv, res, log)
