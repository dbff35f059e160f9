"""Colour augmentation as Monodepth2 does it: with probability 0.5, one ``ColorJitter`` draw
(brightness, contrast, saturation ±0.2, hue ±0.1, the four in a random order) applied to every frame
of a sample; otherwise the frames unchanged.

The operations are torchvision's tensor formulas (torchvision is not needed):
brightness ``clamp(f·x)``; contrast ``clamp(f·x + (1 − f)·mean(grey(x)))`` with the mean over each
frame; saturation ``clamp(f·x + (1 − f)·grey(x))``; hue: RGB -> HSV, ``h <- (h + f) mod 1``, HSV -> RGB;
grey = 0.2989·R + 0.587·G + 0.114·B. Randomness comes from ``torch``'s global RNG unless a generator
is given (the training loader seeds it per sample).
"""

from __future__ import annotations

import torch

#: Monodepth2's ranges (factor in [1 − b, 1 + b] for brightness, contrast, saturation; hue in ±h)
BRIGHTNESS, CONTRAST, SATURATION, HUE = 0.2, 0.2, 0.2, 0.1
PROBABILITY = 0.5


def grey(x: torch.Tensor) -> torch.Tensor:
    """``(..., 3, H, W) -> (..., 1, H, W)``: ITU-R 601 luma as torchvision's ``rgb_to_grayscale``."""
    return (0.2989 * x[..., 0, :, :] + 0.587 * x[..., 1, :, :] + 0.114 * x[..., 2, :, :]).unsqueeze(-3)


def rgb_to_hsv(x: torch.Tensor) -> torch.Tensor:
    """``(..., 3, H, W)`` RGB in [0, 1] -> HSV, each in [0, 1] (h = 0 for grey pixels)."""
    r, g, b = x.unbind(-3)
    maxc, minc = x.max(-3).values, x.min(-3).values
    delta = maxc - minc
    s = torch.where(maxc > 0, delta / torch.where(maxc > 0, maxc, torch.ones_like(maxc)), torch.zeros_like(maxc))
    d = torch.where(delta > 0, delta, torch.ones_like(delta))
    rc, gc, bc = (maxc - r) / d, (maxc - g) / d, (maxc - b) / d
    h = torch.where(maxc == r, bc - gc, torch.where(maxc == g, 2.0 + rc - bc, 4.0 + gc - rc))
    h = torch.where(delta > 0, (h / 6.0) % 1.0, torch.zeros_like(h))
    return torch.stack([h, s, maxc], -3)


def hsv_to_rgb(x: torch.Tensor) -> torch.Tensor:
    """Inverse of ``rgb_to_hsv``."""
    h, s, v = x.unbind(-3)
    i = torch.floor(h * 6.0)
    f = h * 6.0 - i
    i = i.to(torch.int64) % 6
    p, q, t = v * (1 - s), v * (1 - s * f), v * (1 - s * (1 - f))
    table = [(v, t, p), (q, v, p), (p, v, t), (p, q, v), (t, p, v), (v, p, q)]
    out = torch.zeros_like(x)
    for k, (r, g, b) in enumerate(table):
        m = (i == k).unsqueeze(-3)
        out = torch.where(m, torch.stack([r, g, b], -3), out)
    return out


def adjust(x: torch.Tensor, op: int, f: float) -> torch.Tensor:
    """One jitter operation on ``(..., 3, H, W)``: op 0 brightness, 1 contrast, 2 saturation (factor
    ``f``), 3 hue (shift ``f`` in turns)."""
    if op == 0:
        return (x * f).clamp(0, 1)
    if op == 1:
        mean = grey(x).mean((-3, -2, -1), keepdim=True)
        return (f * x + (1 - f) * mean).clamp(0, 1)
    if op == 2:
        return (f * x + (1 - f) * grey(x)).clamp(0, 1)
    if x.device.type == "cpu" and x.dtype == torch.float32:
        return _hue_cv2(x, f, torch.empty(x.shape, dtype=x.dtype))
    hsv = rgb_to_hsv(x)
    hsv = torch.stack([(hsv[..., 0, :, :] + f) % 1.0, hsv[..., 1, :, :], hsv[..., 2, :, :]], -3)
    return hsv_to_rgb(hsv)


def _hue_cv2(x: torch.Tensor, f: float, out: torch.Tensor) -> torch.Tensor:
    """The hue shift through OpenCV's float32 HSV conversion (the same formulas, H in degrees; about
    twenty times faster than the tensor version on a CPU): ``(..., 3, H, W)`` float32 into ``out``
    (same shape, contiguous; may be ``x``), which is returned."""
    import cv2
    import numpy as np

    flat, dst = x.reshape(-1, *x.shape[-3:]), out.view(-1, *out.shape[-3:])
    shift = np.float32(360.0 * f)
    for i in range(flat.shape[0]):
        planes = flat[i].contiguous().numpy()
        hsv = cv2.cvtColor(cv2.merge(list(planes)), cv2.COLOR_RGB2HSV)  # merge: CHW -> HWC
        h = hsv[..., 0]  # the hue channel, a view (shifted in place)
        h += shift
        np.subtract(h, np.float32(360.0), out=h, where=h >= 360.0)
        np.add(h, np.float32(360.0), out=h, where=h < 0.0)
        rgb = cv2.cvtColor(hsv, cv2.COLOR_HSV2RGB)
        outs = list(dst[i].numpy()) if dst[i].is_contiguous() else []
        got = cv2.split(rgb, outs) if outs else ()  # HWC -> CHW, straight into the output
        if not outs or any(g.ctypes.data != o.ctypes.data for g, o in zip(got, outs, strict=True)):
            dst[i].copy_(torch.from_numpy(rgb).permute(2, 0, 1))  # (OpenCV wrote elsewhere)
    return out.clamp_(0, 1)


def _grey_into(x: torch.Tensor, tmp: torch.Tensor) -> torch.Tensor:
    """``grey(x)`` with the same float operations in the same order, in fewer passes: ``x (F, 3, H, W)``
    -> a new ``(F, 1, H, W)``; ``tmp (F, H, W)`` scratch."""
    g = torch.mul(x[:, 0], 0.2989)
    g += torch.mul(x[:, 1], 0.587, out=tmp)
    g += torch.mul(x[:, 2], 0.114, out=tmp)
    return g.unsqueeze(-3)


def _apply_cpu(frames: torch.Tensor, order: list[int], factors: list[float]) -> torch.Tensor:
    """``apply`` for CPU float32 ``(F, 3, H, W)`` frames: each operation's float arithmetic exactly as
    ``adjust`` does it (bit-identical results), written into one output buffer in place instead of a
    new tensor per elementary operation (the time is memory traffic and fresh pages)."""
    y = torch.empty_like(frames)
    tmp = torch.empty(frames.shape[:1] + frames.shape[2:], dtype=frames.dtype)
    src = frames
    for op in order:
        f = factors[op]
        if op == 0:
            torch.mul(src, f, out=y).clamp_(0, 1)
        elif op == 1:
            mean = _grey_into(src, tmp).mean((-3, -2, -1), keepdim=True)
            torch.mul(src, f, out=y).add_((1 - f) * mean).clamp_(0, 1)
        elif op == 2:
            g = _grey_into(src, tmp).mul_(1 - f)
            torch.mul(src, f, out=y).add_(g).clamp_(0, 1)
        else:
            _hue_cv2(src, f, y)
        src = y
    return y


def draw(gen: torch.Generator | None = None) -> tuple[list[int], list[float]] | None:
    """One Monodepth2 draw: None (no jitter, probability 1 − PROBABILITY) or (order of the four
    operations, their factors indexed by operation)."""
    if float(torch.rand((), generator=gen)) >= PROBABILITY:
        return None
    order = torch.randperm(4, generator=gen).tolist()
    u = torch.rand(4, generator=gen).tolist()
    factors = [1 - BRIGHTNESS + 2 * BRIGHTNESS * u[0], 1 - CONTRAST + 2 * CONTRAST * u[1],
               1 - SATURATION + 2 * SATURATION * u[2], -HUE + 2 * HUE * u[3]]
    return order, factors


def apply(frames: torch.Tensor, params: tuple[list[int], list[float]] | None) -> torch.Tensor:
    """``frames (F, 3, H, W)`` (or any ``(..., 3, H, W)``, each leading index one image) jittered by
    ``params`` from ``draw``; a copy when ``params`` is None."""
    if params is None:
        return frames.clone()
    order, factors = params
    if frames.device.type == "cpu" and frames.dtype == torch.float32 and frames.dim() == 4:
        return _apply_cpu(frames.contiguous(), order, factors)
    x = frames
    for op in order:
        x = adjust(x, op, factors[op])
    return x


def monodepth2_jitter(frames: torch.Tensor, gen: torch.Generator | None = None) -> torch.Tensor:
    """``frames (F, 3, H, W)`` in [0, 1] -> the colour-augmented frames (one draw for all F)."""
    return apply(frames, draw(gen))
