"""Sample PNGs during training: input, depth colour map, reconstruction, loss mask (matplotlib, Agg)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ..fsutil import atomic_path


def write_sample(path: str | Path, image, depth, recon, mask, title: str = "") -> Path:
    """image/recon ``(3, H, W)``, depth/mask ``(1, H, W)`` (tensors or arrays) -> a 2×2 PNG at ``path``."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    def np_(x):
        return x.detach().float().cpu().numpy() if hasattr(x, "detach") else np.asarray(x)

    img, rec = np_(image).transpose(1, 2, 0), np_(recon).transpose(1, 2, 0)
    d, m = np_(depth)[0], np_(mask)[0]
    H, W = d.shape
    fig, ax = plt.subplots(2, 2, figsize=(2 * max(4, 6 * W / max(H, W)), 2 * max(2, 6 * H / max(H, W)) + 0.6))
    ax[0, 0].imshow(np.clip(img, 0, 1))
    ax[0, 0].set_title("input t")
    inv = 1.0 / np.maximum(d, 1e-3)
    im = ax[0, 1].imshow(inv, cmap="magma", vmin=np.percentile(inv, 1), vmax=np.percentile(inv, 99))
    ax[0, 1].set_title("1 / D (predicted)")
    fig.colorbar(im, ax=ax[0, 1], fraction=0.03)
    ax[1, 0].imshow(np.clip(rec, 0, 1))
    ax[1, 0].set_title("reconstruction from t-1")
    ax[1, 1].imshow(m, cmap="gray", vmin=0, vmax=1)
    ax[1, 1].set_title(f"loss mask ({100 * m.mean():.0f}% used)")
    for a in ax.flat:
        a.axis("off")
    if title:
        fig.suptitle(title)
    fig.tight_layout()
    with atomic_path(path, suffix=".png") as tmp:
        fig.savefig(tmp, dpi=80, format="png")
    plt.close(fig)
    return Path(path)
