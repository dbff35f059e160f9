"""Each loss term against values computed by hand on tiny tensors."""

from __future__ import annotations

import math

import numpy as np
import pytest
import torch

from urdn_cli.train import losses as L
from urdn_cli.train.objective import scale_translation


def const(v, shape=(1, 3, 3, 3)):
    return torch.full(shape, float(v))


def test_ssim_of_constant_images_by_hand():
    # σ = 0 everywhere: SSIM = (2ab + C1)/(a² + b² + C1) = 0.3001/0.3401
    d = L.ssim_dissimilarity(const(0.5), const(0.3))
    expect = (1 - 0.3001 / 0.3401) / 2
    torch.testing.assert_close(d, torch.full_like(d, expect))
    assert float(L.ssim_dissimilarity(const(0.4), const(0.4)).max()) == pytest.approx(0.0, abs=1e-7)


def test_ssim_window_by_hand():
    # one 3×3 image; at the centre pixel the 3×3 window is the whole image (no padding involved)
    x = torch.tensor([[0.1, 0.2, 0.3], [0.4, 0.5, 0.6], [0.7, 0.8, 0.9]]).view(1, 1, 3, 3)
    y = torch.full_like(x, 0.5)
    mx, my = 0.5, 0.5
    sxx = float(((x - mx) ** 2).mean())  # 0.06667
    n = (2 * mx * my + L.C1) * (0 + L.C2)
    dd = (mx**2 + my**2 + L.C1) * (sxx + 0 + L.C2)
    assert float(L.ssim_dissimilarity(x, y)[0, 0, 1, 1]) == pytest.approx((1 - n / dd) / 2, rel=1e-5)


def test_ssim_equals_monodepth2s_avg_pool_formulation_with_gradients():
    """Monodepth2's layers.SSIM (ReflectionPad2d(1), AvgPool2d(3, 1) of x, y, x², y², xy),
    transcribed with F.avg_pool2d, against ours (separable box sums): values and gradients."""
    import torch.nn.functional as F

    def monodepth2_ssim(x, y):
        x, y = F.pad(x, (1, 1, 1, 1), mode="reflect"), F.pad(y, (1, 1, 1, 1), mode="reflect")
        mu_x, mu_y = F.avg_pool2d(x, 3, 1), F.avg_pool2d(y, 3, 1)
        sigma_x = F.avg_pool2d(x**2, 3, 1) - mu_x**2
        sigma_y = F.avg_pool2d(y**2, 3, 1) - mu_y**2
        sigma_xy = F.avg_pool2d(x * y, 3, 1) - mu_x * mu_y
        n = (2 * mu_x * mu_y + L.C1) * (2 * sigma_xy + L.C2)
        d = (mu_x**2 + mu_y**2 + L.C1) * (sigma_x + sigma_y + L.C2)
        return torch.clamp((1 - n / d) / 2, 0, 1)

    g = torch.Generator().manual_seed(0)
    x = torch.rand(2, 3, 9, 13, generator=g, dtype=torch.float64)
    y = (x + 0.2 * torch.rand(2, 3, 9, 13, generator=g, dtype=torch.float64)).clamp(0, 1)
    xa, xb = x.clone().requires_grad_(True), x.clone().requires_grad_(True)
    a, b = L.ssim_dissimilarity(xa, y), monodepth2_ssim(xb, y)
    torch.testing.assert_close(a, b, atol=1e-12, rtol=0)
    a.sum().backward()
    b.sum().backward()
    torch.testing.assert_close(xa.grad, xb.grad, atol=1e-10, rtol=0)


def test_photometric_mix():
    p = L.photometric(const(0.5), const(0.3), 0.85)
    expect = 0.85 * (1 - 0.3001 / 0.3401) / 2 + 0.15 * 0.2
    torch.testing.assert_close(p, torch.full((1, 1, 3, 3), expect))
    torch.testing.assert_close(L.photometric(const(0.5), const(0.3), 0.0), torch.full((1, 1, 3, 3), 0.2))


def test_min_over_sources_ignores_invalid():
    a = torch.tensor([0.2, 0.5, 0.7, 0.9]).view(1, 1, 1, 4)
    b = torch.tensor([0.3, 0.1, 0.6, 0.8]).view(1, 1, 1, 4)
    va = torch.tensor([True, True, False, False]).view(1, 1, 1, 4)
    vb = torch.tensor([True, False, True, False]).view(1, 1, 1, 4)
    m, v = L.min_over_sources([a, b], [va, vb])
    torch.testing.assert_close(m.flatten(), torch.tensor([0.2, 0.5, 0.6, 0.0]))
    assert v.flatten().tolist() == [True, True, True, False]


def test_automask_is_strict():
    r = torch.tensor([0.1, 0.2, 0.3]).view(1, 1, 1, 3)
    i = torch.tensor([0.2, 0.2, 0.1]).view(1, 1, 1, 3)
    assert L.automask(r, i).flatten().tolist() == [True, False, False]


def test_percentile_clip_matches_numpy():
    vals = torch.arange(1.0, 21.0).view(1, 1, 4, 5)
    mask = torch.ones_like(vals, dtype=torch.bool)
    mask[0, 0, 0, 0] = False  # the 1 does not count
    out = L.percentile_clip(vals, mask, 95.0)
    thr = np.percentile(np.arange(2.0, 21.0), 95)  # 19.1
    assert thr == pytest.approx(19.1)
    torch.testing.assert_close(out.flatten(), torch.clamp(torch.arange(1.0, 21.0), max=float(thr)))
    # per image: a second image with its own threshold, and an empty mask leaves values alone
    two = torch.stack([vals[0], 10 * vals[0]])
    m2 = torch.stack([mask[0], torch.zeros_like(mask[0])])
    out2 = L.percentile_clip(two, m2, 95.0)
    assert float(out2[0].max()) == pytest.approx(19.1) and float(out2[1].max()) == 200.0


def test_smoothness_by_hand():
    disp = torch.tensor([[1.0, 2.0, 3.0], [1.0, 1.0, 1.0]]).view(1, 1, 2, 3)
    img = torch.zeros(1, 3, 2, 3)
    # d = disp / 1.5; mean |∂x d| = (2/3 + 2/3 + 0 + 0)/4 = 1/3; mean |∂y d| = (0 + 2/3 + 4/3)/3 = 2/3
    assert float(L.smoothness(disp, img)) == pytest.approx(1.0, rel=1e-6)
    # an image edge between columns 0 and 1 (|ΔI| = 1 in every channel) damps that gradient by e⁻¹
    img[..., 1:] = 1.0
    expect = (2 / 3 * math.exp(-1) + 2 / 3) / 4 + 2 / 3
    assert float(L.smoothness(disp, img)) == pytest.approx(expect, rel=1e-6)
    # scale invariant: inverse depth ×7 gives the same loss
    assert float(L.smoothness(7 * disp, img)) == pytest.approx(expect, rel=1e-6)


def test_consistency_and_masked_mean():
    a = torch.tensor([1.0, 2.0, 4.0, 8.0]).view(1, 1, 1, 4)
    b = torch.tensor([1.5, 2.0, 3.0, 0.0]).view(1, 1, 1, 4)
    v = torch.tensor([True, True, True, False]).view(1, 1, 1, 4)
    c, n = L.consistency(a, b, v)
    assert n == 3 and float(c) == pytest.approx(0.5)
    z, n0 = L.masked_mean(a.requires_grad_(), torch.zeros_like(v))
    assert n0 == 0 and float(z.detach()) == 0.0
    z.backward()
    assert torch.isfinite(a.grad).all()


def test_scale_normalisation():
    T = torch.eye(4).repeat(3, 1, 1)
    T[0, :3, 3] = torch.tensor([3.0, 0.0, 4.0])
    T[1, :3, 3] = torch.tensor([0.03, 0.0, 0.04])
    T[2, :3, 3] = torch.tensor([0.3, 0.0, 0.4])
    out = scale_translation(T, torch.tensor([2.0, 2.0, float("nan")]))
    torch.testing.assert_close(out[0, :3, 3], torch.tensor([1.2, 0.0, 1.6]))
    torch.testing.assert_close(out[1, :3, 3], torch.tensor([1.2, 0.0, 1.6]))  # the network's scale is gone
    torch.testing.assert_close(out[2], T[2])  # no odometry: unchanged (scale-ambiguous)
    torch.testing.assert_close(out[:, :3, :3], T[:, :3, :3])
    # zero translation and zero displacement: finite values and gradients
    t = torch.zeros(1, 3, requires_grad=True)
    Tz = torch.eye(4)[None].clone()
    Tz[:, :3, 3] = t
    o = scale_translation(Tz, torch.zeros(1))
    o.sum().backward()
    assert torch.isfinite(o).all() and torch.isfinite(t.grad).all()
