"""Conversion plot: r(θ) of source and target on one axis, and the residual heat map over the image."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from ..cameras import Camera


def radial_profile(camera: Camera, theta: np.ndarray) -> np.ndarray:
    """The image radius in pixels of rays at incidence ``theta`` ``(N,)``. NaN outside the camera's domain.

    The radius is taken along +u from the principal point.
    """
    rays = np.stack([np.sin(theta), np.zeros_like(theta), np.cos(theta)], -1)
    uv, ok = camera.project(rays)
    return np.where(ok, uv[:, 0] - camera.params["cx"], np.nan)


def residual_map(source: Camera, target: Camera, step: int | None = None) -> np.ndarray:
    """``‖target.project(source.unproject(uv)) − uv‖`` on a regular pixel grid ``(H/step, W/step)``.

    NaN where the source has no ray, or the target cannot project it.
    """
    step = step or max(1, int(math.ceil(max(source.width, source.height) / 320)))
    uv = source.pixel_grid()[::step, ::step]
    rays, ok = source.unproject(uv)
    proj, ok2 = target.project(rays)
    r = np.linalg.norm(proj - uv, axis=-1)
    return np.where(ok & ok2, r, np.nan)


def max_incidence(camera: Camera) -> float:
    """The largest incidence angle in radians over the image's border pixels, where it is largest."""
    w, h = camera.width, camera.height
    u, v = np.arange(w, dtype=np.float64), np.arange(h, dtype=np.float64)
    edge = np.concatenate([np.stack([u, np.zeros(w)], -1), np.stack([u, np.full(w, h - 1.0)], -1),
                           np.stack([np.zeros(h), v], -1), np.stack([np.full(h, w - 1.0), v], -1)])
    rays, ok = camera.unproject(edge)
    if not ok.any():
        return math.nan
    return float(np.arccos(np.clip(rays[ok, 2], -1, 1)).max())


def plot_conversion(source: Camera, target: Camera, path: str | Path, report: dict | None = None) -> Path:
    """Write the PNG atomically: left, r(θ) of both; right, the residual heat map. Returns the path."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from ..fsutil import atomic_path

    tmax = max_incidence(source)
    tmax = tmax if math.isfinite(tmax) else source.max_theta
    theta = np.linspace(0.0, min(tmax * 1.05, math.pi * 0.999), 400)
    fig, (a, b) = plt.subplots(1, 2, figsize=(12, 4.5), gridspec_kw={"width_ratios": [1, 1.3]})
    a.plot(np.degrees(theta), radial_profile(source, theta), label=f"source: {source.model}", lw=2)
    a.plot(np.degrees(theta), radial_profile(target, theta), "--", label=f"target: {target.model}", lw=1.5)
    a.axvline(math.degrees(tmax), color="grey", lw=0.8, ls=":", label="image edge (max θ)")
    a.set_xlabel("incidence angle θ [deg]")
    a.set_ylabel("image radius r(θ) [px]")
    a.set_title("radial profile")
    a.legend(loc="upper left")
    a.grid(alpha=0.3)
    m = residual_map(source, target)
    finite = m[np.isfinite(m)]
    vmax = float(np.percentile(finite, 99.5)) if finite.size else 1.0
    im = b.imshow(m, cmap="magma", vmin=0, vmax=max(vmax, 1e-6),
                  extent=(-0.5, source.width - 0.5, source.height - 0.5, -0.5))
    fig.colorbar(im, ax=b, label="reprojection error [px] (blank: not representable)")
    title = f"{source.model} → {target.model}"
    if report:
        title += (f"   rms {report['rms_px']:.3g} px · p99 {report['p99_px']:.3g} · "
                  f"max {report['max_px']:.3g} · coverage {100 * report['coverage']:.1f} %")
    b.set_title(title, fontsize=9)
    b.set_xlabel("u [px]")
    b.set_ylabel("v [px]")
    fig.tight_layout()
    path = Path(path)
    with atomic_path(path, suffix=".png") as tmp:
        fig.savefig(tmp, dpi=100, format="png")
    plt.close(fig)
    return path
