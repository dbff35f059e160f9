"""The renderer's faster kernels give the same numbers, bit for bit, as the plain formulas they replace
(the formulas as they stood before issue 18, kept here as the references)."""

from __future__ import annotations

import math

import numpy as np
import torch

from urdn_cli.data.synthetic import raycast, texture


def _argmin_face_normal(lb: torch.Tensor, size: torch.Tensor) -> torch.Tensor:
    face = torch.cat([lb.abs(), (size - lb).abs()], -1).argmin(-1)
    sign = torch.where(face >= 3, 1.0, -1.0).to(lb.dtype)
    return torch.zeros_like(lb).scatter_(-1, (face % 3)[:, None], sign[:, None])


def test_nearest_face_normal_is_argmin_over_the_six_faces_ties_included():
    g = torch.Generator().manual_seed(0)
    size = torch.rand(6000, 3, generator=g) * 5 + 0.1
    lb = torch.rand(6000, 3, generator=g) * size
    lb[::3, 0] = 0.0  # on a face: distance 0 ties with nothing else ...
    lb[::5, 1] = 0.0  # ... or with another face (edges)
    lb[::7, 2] = size[::7, 2]  # the far face
    lb[::11] = size[::11] / 2  # the centre: three pairs of equal distances
    lb[::13, :2] = 0.0  # corners
    lb[::17] = -lb[::17] * 1e-3  # just outside (float rounding of a hit)
    new, ref = raycast.nearest_face_normal(lb, size), _argmin_face_normal(lb, size)
    assert torch.equal(new, ref)
    assert set(torch.unique(new.abs().sum(1)).tolist()) == {1.0}  # one unit axis each


def _packet_bounds_f64(d: torch.Tensor, ok: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
    d = d.double()
    inf = torch.tensor(math.inf, dtype=d.dtype)
    m = ok[..., None]
    return torch.where(m, d, inf).amin(1), torch.where(m, d, -inf).amax(1)


def test_packet_bounds_reduced_in_float32_equal_the_float64_reduction():
    g = np.random.default_rng(1)
    d = torch.as_tensor(g.normal(size=(50, 64, 3)), dtype=torch.float32)
    ok = torch.as_tensor(g.uniform(size=(50, 64)) > 0.3)
    ok[7] = False  # an empty tile: +inf / -inf
    for new, ref in zip(raycast.packet_bounds(d, ok), _packet_bounds_f64(d, ok), strict=True):
        assert new.dtype == torch.float64 and torch.equal(new, ref)
    assert torch.isinf(raycast.packet_bounds(d, ok)[0][7]).all()


def _value_noise_plain(x, y, seed):
    fx, fy = torch.floor(x), torch.floor(y)
    tx, ty = x - fx, y - fy
    tx = tx * tx * (3 - 2 * tx)
    ty = ty * ty * (3 - 2 * ty)
    h = fx.to(torch.int32) * 1619 + fy.to(torch.int32) * 31337 + (seed.to(torch.int32) * 6971)
    tab = texture._table(x.device)
    a, b, c, d = (tab[((h + k) & 0xFFFF).long()] for k in (0, 1619, 31337, 32956))
    ab = a + (b - a) * tx
    return ab + (c + (d - c) * tx - ab) * ty


def _fbm_plain(x, y, seed, base, octaves):
    out = torch.zeros_like(x)
    amp, total, f = 1.0, 0.0, base
    for k in range(octaves):
        out = out + amp * _value_noise_plain(x * f, y * f, seed + 101 * k)
        total += amp
        amp *= 0.55
        f *= 2.0
    return out / total


def test_value_noise_and_fbm_in_place_equal_the_plain_formulas():
    g = torch.Generator().manual_seed(2)
    x = torch.rand(20000, generator=g) * 400 - 100
    y = torch.rand(20000, generator=g) * 40 - 20
    x[:50] = torch.arange(50.0) - 25  # on the lattice
    seed = torch.randint(0, 1 << 20, (20000,), generator=g)
    assert torch.equal(texture.value_noise(x, y, seed), _value_noise_plain(x, y, seed))
    for base, octaves in ((0.5, 5), (1.5, 4), (2.0, 4)):
        new = texture.fbm(x, y, seed, base, octaves)
        assert torch.equal(new, _fbm_plain(x, y, seed, base, octaves))
        assert 0.0 <= float(new.min()) and float(new.max()) < 1.0 and float(new.std()) > 0.05
