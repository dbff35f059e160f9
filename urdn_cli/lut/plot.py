"""A picture of a table: incidence angle of every pixel's ray, the 90° contour, invalid pixels."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ..fsutil import atomic_path
from .table import Lut


def incidence_deg(lut: Lut, s: int = 0) -> np.ndarray:
    """Incidence angle θ in degrees of every pixel of scale ``s``, float64 ``(H_s, W_s)``; NaN where invalid."""
    z = np.clip(lut.rays(s)[..., 2].astype(np.float64), -1.0, 1.0)
    theta = np.degrees(np.arccos(z))
    theta[~lut.valid(s)] = np.nan
    return theta


def plot_incidence(lut: Lut, path: str | Path, s: int = 0) -> Path:
    """Write a PNG of scale ``s``'s incidence angles: contours every 15°, 90° in bold, invalid pixels grey."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    theta = incidence_deg(lut, s)
    w, h = lut.scale_size(s)
    fig, ax = plt.subplots(figsize=(8, 8 * h / w + 0.8), dpi=100)
    ax.set_facecolor("0.6")
    im = ax.imshow(theta, cmap="viridis", interpolation="nearest")
    finite = theta[np.isfinite(theta)]
    if finite.size and finite.max() > 15:
        levels = np.arange(15, finite.max(), 15)
        cs = ax.contour(theta, levels=levels, colors="white", linewidths=0.6)
        ax.clabel(cs, fmt="%d°", fontsize=7)
        if finite.max() > 90:
            ax.contour(theta, levels=[90], colors="red", linewidths=1.5)
    fig.colorbar(im, ax=ax, label="incidence angle (°)", shrink=0.8)
    cam = lut.camera
    ax.set_title(f"{cam.name} ({cam.model}) scale {s} {w}x{h}: valid {100 * lut.valid(s).mean():.2f} %, "
                 f"max {np.nanmax(theta) if finite.size else float('nan'):.1f}°", fontsize=9)
    ax.set_xlabel("u (px)")
    ax.set_ylabel("v (px)")
    fig.tight_layout()
    path = Path(path)
    with atomic_path(path, suffix=".png") as tmp:
        fig.savefig(tmp, format="png")
    plt.close(fig)
    return path
