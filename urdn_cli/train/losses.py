"""Loss terms, each a pure function on tensors (hand-checkable on tiny inputs).

- ``ssim_dissimilarity``: (1 − SSIM)/2 over 3×3 windows (reflection padding, C1 = 0.01², C2 = 0.03²).
- ``photometric``: ω·(1 − SSIM)/2 + (1 − ω)·L1, channel mean, ω = 0.85.
- ``min_over_sources``: per-pixel minimum over the source frames, invalid sources excluded.
- ``automask``: keep pixels where the warped source beats every un-warped source (Monodepth2).
- ``percentile_clip``: per image, clip the per-pixel loss at its q-th percentile over valid pixels
  (batched over the images, on the device).
- ``smoothness``: edge-aware smoothness of the mean-normalised inverse depth.
- ``consistency``: cross-sequence depth consistency (FisheyeDistanceNet): |D_tgt→src − D_src(p')|.
"""

from __future__ import annotations

import torch
import torch.nn.functional as F

C1, C2 = 0.01**2, 0.03**2
#: loss given to invalid pixels before a minimum (larger than any photometric loss, finite)
BIG = 1e4


def box3(a: torch.Tensor) -> torch.Tensor:
    """Mean over 3×3 windows without padding: ``(..., H, W) -> (..., H − 2, W − 2)``. Separable sums
    of shifted views; on CPU about twice as fast as ``avg_pool2d(a, 3, 1)`` (forward and backward),
    equal to it to float rounding."""
    h = a[..., :, :-2] + a[..., :, 1:-1] + a[..., :, 2:]
    return (h[..., :-2, :] + h[..., 1:-1, :] + h[..., 2:, :]) * (1.0 / 9.0)


def ssim_dissimilarity(x: torch.Tensor, y: torch.Tensor) -> torch.Tensor:
    """``(B, C, H, W) × 2 -> (B, C, H, W)``: clamp((1 − SSIM)/2, 0, 1), 3×3 mean windows, reflect pad
    (Monodepth2's SSIM; the five window means in one pass over a stacked tensor)."""
    C = x.shape[1]
    xp, yp = F.pad(x, (1, 1, 1, 1), mode="reflect"), F.pad(y, (1, 1, 1, 1), mode="reflect")
    mu_x, mu_y, exx, eyy, exy = box3(torch.cat([xp, yp, xp * xp, yp * yp, xp * yp], 1)).split(C, 1)
    mxy, mxx, myy = mu_x * mu_y, mu_x * mu_x, mu_y * mu_y
    n = (2 * mxy + C1) * (2 * (exy - mxy) + C2)
    d = (mxx + myy + C1) * (exx - mxx + eyy - myy + C2)
    return torch.clamp((1 - n / d) / 2, 0, 1)


def photometric(pred: torch.Tensor, target: torch.Tensor, omega: float = 0.85) -> torch.Tensor:
    """``(B, C, H, W) × 2 -> (B, 1, H, W)``: ω·mean_c (1−SSIM)/2 + (1−ω)·mean_c |pred − target|."""
    l1 = (pred - target).abs().mean(1, keepdim=True)
    if omega == 0:
        return l1
    return omega * ssim_dissimilarity(pred, target).mean(1, keepdim=True) + (1 - omega) * l1


def min_over_sources(losses: list[torch.Tensor], valids: list[torch.Tensor]) -> tuple[torch.Tensor, torch.Tensor]:
    """Per-pixel minimum over sources. Each loss ``(B, 1, H, W)``, valid ``(B, 1, H, W)`` bool ->
    (min loss ``(B, 1, H, W)``, valid-in-any ``(B, 1, H, W)``). Invalid entries never win; a pixel with
    no valid source gets loss 0 and valid False."""
    stack = torch.cat([torch.where(v, l, torch.full_like(l, BIG)) for l, v in zip(losses, valids, strict=True)], 1)
    any_valid = torch.stack([v[:, 0] for v in valids], 1).any(1, keepdim=True)
    m = stack.min(1, keepdim=True).values
    return torch.where(any_valid, m, torch.zeros_like(m)), any_valid


def automask(reprojection: torch.Tensor, identity: torch.Tensor) -> torch.Tensor:
    """``(B, 1, H, W) × 2 -> (B, 1, H, W)`` bool: True where the warped loss is strictly lower than the
    identity (un-warped source) loss, i.e. the pixel is not static relative to the camera."""
    return reprojection < identity


def percentile_clip(loss: torch.Tensor, mask: torch.Tensor, q: float = 95.0) -> torch.Tensor:
    """Clip each image's per-pixel loss at its q-th percentile over masked pixels (linear
    interpolation, as numpy's default). ``(B, 1, H, W), (B, 1, H, W) bool -> (B, 1, H, W)``; an image
    with no masked pixel is left alone.

    Batched over the images with no host synchronisation: unmasked pixels sort to the end as +inf,
    the per-image count n gives the position q/100·(n − 1) between two order statistics."""
    thr = masked_percentile(loss.detach().float(), mask, q).to(loss.dtype)
    return torch.minimum(loss, thr.view(-1, *([1] * (loss.dim() - 1))))


def masked_percentile(x: torch.Tensor, mask: torch.Tensor, q: float) -> torch.Tensor:
    """Per-image q-th percentile of ``x`` over ``mask`` (numpy's linear method): ``(B, ...) × 2 -> (B,)``;
    +inf for an image with an empty mask. Runs on the device, no ``.item()``."""
    B = x.shape[0]
    flat = torch.where(mask.reshape(B, -1), x.reshape(B, -1), torch.full_like(x.reshape(B, -1), torch.inf))
    srt = flat.sort(1).values
    n = mask.reshape(B, -1).sum(1)
    pos = (n - 1).clamp(min=0).to(srt.dtype) * (q / 100.0)
    lo = pos.floor()
    hi = torch.minimum(lo + 1, (n - 1).clamp(min=0).to(srt.dtype))
    a = srt.gather(1, lo.long().unsqueeze(1))[:, 0]
    b = srt.gather(1, hi.long().unsqueeze(1))[:, 0]
    frac = pos - lo
    # a + (b − a)·frac, written so that frac = 0 never multiplies an infinite b
    val = torch.where(frac > 0, a + (b - a) * frac, a)
    return torch.where(n > 0, val, torch.full_like(val, torch.inf))


def masked_mean(x: torch.Tensor, mask: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
    """(mean of x over mask, count as a 0-dim integer tensor); 0 (finite, graph kept) when the mask
    is empty. Nothing leaves the device (no host synchronisation)."""
    m = mask.to(x.dtype)
    n = mask.sum()
    return (x * m).sum() / n.clamp(min=1).to(x.dtype), n


def smoothness(inv_depth: torch.Tensor, image: torch.Tensor) -> torch.Tensor:
    """Edge-aware smoothness. inv_depth ``(B, 1, H, W)``, image ``(B, 3, H, W)`` -> scalar.

    d = inv_depth / mean(inv_depth) per image; mean |∂x d|·exp(−mean_c |∂x I|) + same along y."""
    d = inv_depth / (inv_depth.mean((2, 3), keepdim=True) + 1e-7)
    gdx = (d[..., :, :-1] - d[..., :, 1:]).abs()
    gdy = (d[..., :-1, :] - d[..., 1:, :]).abs()
    gix = (image[..., :, :-1] - image[..., :, 1:]).abs().mean(1, keepdim=True)
    giy = (image[..., :-1, :] - image[..., 1:, :]).abs().mean(1, keepdim=True)
    return (gdx * torch.exp(-gix)).mean() + (gdy * torch.exp(-giy)).mean()


def consistency(predicted_in_source: torch.Tensor, source_sampled: torch.Tensor, valid: torch.Tensor):
    """Cross-sequence depth consistency: ``(B, 1, H, W)`` D of the target's points seen from the
    source (‖X'‖ or z'), the source's own D sampled at p', valid mask -> (masked mean |a − b|,
    count as a 0-dim tensor)."""
    return masked_mean((predicted_in_source - source_sampled).abs(), valid)
