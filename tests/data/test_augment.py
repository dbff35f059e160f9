"""Monodepth2-style colour augmentation: torchvision's formulas checked by hand and against colorsys."""

from __future__ import annotations

import colorsys

import pytest
import torch

from urdn_cli.data import augment as A


def _img(seed=0, shape=(3, 5, 7)):
    return torch.rand(*shape, generator=torch.Generator().manual_seed(seed), dtype=torch.float64)


def test_hsv_matches_colorsys_and_round_trips():
    x = _img(1)
    x[:, 0, 0] = 0.4  # a grey pixel: hue 0, saturation 0
    hsv = A.rgb_to_hsv(x)
    for i in range(5):
        for j in range(7):
            ref = colorsys.rgb_to_hsv(*x[:, i, j].tolist())
            assert hsv[:, i, j].tolist() == pytest.approx(ref, abs=1e-12)
    torch.testing.assert_close(A.hsv_to_rgb(hsv), x, rtol=0, atol=1e-12)
    shifted = A.adjust(x, 3, 0.07)
    for i, j in ((1, 2), (4, 6)):
        h, s, v = colorsys.rgb_to_hsv(*x[:, i, j].tolist())
        assert shifted[:, i, j].tolist() == pytest.approx(colorsys.hsv_to_rgb((h + 0.07) % 1, s, v), abs=1e-12)


def test_brightness_contrast_saturation_by_hand():
    x = torch.tensor([0.2, 0.5, 0.9], dtype=torch.float64).view(3, 1, 1).expand(3, 1, 2).clone()
    g = 0.2989 * 0.2 + 0.587 * 0.5 + 0.114 * 0.9
    torch.testing.assert_close(A.adjust(x, 0, 1.2)[:, 0, 0], torch.tensor([0.24, 0.6, 1.0], dtype=torch.float64))
    # contrast blends towards the frame's mean grey, saturation towards each pixel's grey
    torch.testing.assert_close(A.adjust(x, 1, 0.8)[:, 0, 0], 0.8 * x[:, 0, 0] + 0.2 * g)
    torch.testing.assert_close(A.adjust(x, 2, 1.1)[:, 0, 0], (1.1 * x[:, 0, 0] - 0.1 * g).clamp(0, 1))


def test_one_draw_for_every_frame_half_of_the_time():
    frames = _img(2, (3, 3, 4, 6)).float()
    gen = torch.Generator().manual_seed(5)
    jittered = 0
    for _ in range(400):
        p = A.draw(gen)
        out = A.apply(frames, p)
        if p is None:
            assert torch.equal(out, frames)
            continue
        jittered += 1
        order, f = p
        assert sorted(order) == [0, 1, 2, 3]
        assert all(0.8 <= v <= 1.2 for v in f[:3]) and -0.1 <= f[3] <= 0.1
        for k in range(3):  # frame by frame with the same draw: identical (contrast uses each frame's own mean)
            torch.testing.assert_close(out[k], A.apply(frames[k], p))
    assert 160 <= jittered <= 240  # p = 0.5: 200 ± 4 standard deviations
    a = A.monodepth2_jitter(frames, torch.Generator().manual_seed(9))
    b = A.monodepth2_jitter(frames, torch.Generator().manual_seed(9))
    assert torch.equal(a, b)


def test_fast_hue_equals_the_tensor_formulas():
    x = _img(4, (2, 3, 16, 20)).float()
    for f in (0.07, -0.09, 0.0999):
        fast = A.adjust(x, 3, f)  # CPU float32: OpenCV
        hsv = A.rgb_to_hsv(x.double())  # the tensor formulas (float64), checked against colorsys above
        ref = A.hsv_to_rgb(torch.stack([(hsv[:, 0] + f) % 1.0, hsv[:, 1], hsv[:, 2]], 1))
        torch.testing.assert_close(fast.double(), ref, rtol=0, atol=2e-6)


def test_cpu_fast_path_is_bit_identical_to_the_operations_one_by_one():
    # apply() on CPU float32 frames works in place in one buffer: the floats must be exactly adjust()'s
    g = torch.Generator().manual_seed(3)
    frames = [torch.rand(3, 3, 24, 40, generator=g), torch.randint(0, 256, (2, 3, 7, 13), generator=g).float() / 255,
              torch.rand(2, 9, 11, 3, generator=g).permute(0, 3, 1, 2)]  # the last not contiguous
    frames[0][:, :, :4] = 0.5  # grey pixels (hue and saturation 0)
    frames[0][:, 0, 4:8] = 1.0  # saturated red: hue wraps around 0
    draws = 0
    for seed in range(40):
        p = A.draw(torch.Generator().manual_seed(seed))
        if p is None:
            continue
        draws += 1
        for x in frames:
            before = x.clone()
            ref = x
            for op in p[0]:
                ref = A.adjust(ref, op, p[1][op])
            out = A.apply(x, p)
            assert torch.equal(out, ref), (seed, p)
            assert torch.equal(x, before)  # the input is left alone
            assert out.data_ptr() != x.data_ptr()
    assert draws > 10
    # the order matters (a check that the comparison can fail)
    x = frames[0]
    f = [1.2, 0.8, 1.2, 0.1]
    assert not torch.equal(A.apply(x, ([0, 1, 2, 3], f)), A.apply(x, ([3, 2, 1, 0], f)))
