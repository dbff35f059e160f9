"""The renderer's faster kernels give the same numbers, bit for bit, as the plain formulas they replace
(the formulas as they stood before issue 18, kept here as the references)."""

from __future__ import annotations

import math

import numpy as np
import pytest
import torch

from urdn_cli.data.synthetic import kernels, raycast, texture
from urdn_cli.data.synthetic import presets as P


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


# ---------------------------------------------------------------- the fused CPU kernels (kernels.py)
needs_numba = pytest.mark.skipif(not kernels.AVAILABLE, reason="numba is not installed")


@pytest.fixture(scope="module")
def street():
    from urdn_cli.data.synthetic import trajectory as TR
    from urdn_cli.data.synthetic import world as Wd

    return TR.make(4), Wd.generate(4, -90.0, 200.0, dynamic=True)


def _hits_equal(a: raycast.Hits, b: raycast.Hits) -> None:
    for k in ("distance", "prim", "normal", "local"):
        assert torch.equal(getattr(a, k), getattr(b, k)), k


@needs_numba
@pytest.mark.parametrize("rig, size", [(P.kitti_rigs()[0], (200, 72)), (P.woodscape_rig(), (160, 120))],
                         ids=["kitti_raw", "woodscape_fv"])
def test_fused_caster_and_albedo_equal_the_torch_code_bit_for_bit(street, rig, size):
    from urdn_cli.data.synthetic.render import CameraRenderer

    traj, world = street
    cam = rig.camera.scaled(*size)
    r = CameraRenderer(cam, rig.T_vehicle_from_cam)
    seen = set()
    for t in (0.0, 1.3, 2.9):
        T = traj.T_world_from_vehicle(t) @ r.T_vehicle_from_cam
        rays = r.rays_t @ torch.as_tensor(T[:3, :3], dtype=torch.float32).T
        fused = raycast.cast_tiles_fused(world, t, T[:3, 3], rays, r.valid_t)
        ref = raycast.cast_tiles_torch(world, t, T[:3, 3], rays, r.valid_t)
        _hits_equal(fused, ref)
        flat = ref.prim.reshape(-1)
        idx = torch.nonzero(flat >= 0).squeeze(1)
        args = (world, flat[idx], ref.normal.reshape(-1, 3)[idx], ref.local.reshape(-1, 3)[idx])
        assert torch.equal(texture.albedo_fused(*args), texture.albedo_torch(*args))
        mats = texture._prim_tables(world)[0]
        seen |= set(mats[flat[idx].numpy()].tolist())
    assert seen >= {1, 2, 3, 4}  # ground, pavement, facades and cars were all textured


@needs_numba
def test_fused_albedo_covers_every_material_branch():
    """Random hits on every primitive, with points on texture edges (lane lines, joints, windows)."""
    from urdn_cli.data.synthetic import world as Wd

    world = Wd.generate(1, -50.0, 120.0, dynamic=False)
    g = torch.Generator().manual_seed(5)
    P_ = 1 + len(world.box_material) + len(world.cyl_material)
    n = 60000
    prim = torch.randint(0, P_, (n,), generator=g)
    local = torch.rand(n, 3, generator=g) * torch.tensor([30.0, 12.0, 9.0]) - torch.tensor([5.0, 6.0, 0.0])
    local[::7, 1] = torch.tensor(3.5)  # lane edge
    local[::11, 0] = torch.tensor(0.6) * torch.randint(-20, 20, (len(local[::11]),), generator=g)  # joints
    normal = torch.zeros(n, 3)
    axis = torch.randint(0, 3, (n,), generator=g)
    normal[torch.arange(n), axis] = torch.where(torch.rand(n, generator=g) > 0.5, 1.0, -1.0)
    mats = texture._prim_tables(world)[0]
    assert set(mats[prim.numpy()].tolist()) == {1, 2, 3, 4, 5, 6}
    fused, ref = texture.albedo_fused(world, prim, normal, local), texture.albedo_torch(world, prim, normal, local)
    assert torch.equal(fused, ref)
    miss = prim.clone()
    miss[::3] = -1  # albedo_per_ray: 0 on a miss
    per_ray = texture.albedo_per_ray(world, miss, normal, local)
    assert torch.equal(per_ray[::3], torch.zeros_like(per_ray[::3]))
    assert torch.equal(per_ray[1::3], texture.albedo_torch(world, prim[1::3], normal[1::3], local[1::3]))


@needs_numba
def test_fused_lidar_sweep_equals_the_torch_code(street, monkeypatch):
    from urdn_cli.data.synthetic import lidar

    traj, world = street
    pose = traj.T_world_from_vehicle(0.7) @ P.kitti_rigs()[0].T_vehicle_from_lidar
    fused = lidar.scan(world, 0.7, pose, azimuth_step_deg=0.2, threads=1)
    monkeypatch.setattr(kernels, "AVAILABLE", False)
    assert np.array_equal(fused, lidar.scan(world, 0.7, pose, azimuth_step_deg=0.2, threads=1))


@needs_numba
def test_fused_cylinder_hits_equal_the_torch_code_with_a_correctly_rounded_root(street):
    """Rays from just outside each pole towards it: the distance of a cylinder hit takes a square root
    that decides its last bit there (|c|² − r² small), which the torch code rounds correctly (in float64)
    as the kernel does: torch's own float32 sqrt is off by an ulp for about 0.6 % of values."""
    traj, world = street
    B = len(world.boxes_at(0.0)[0])
    g = np.random.default_rng(4)
    for (cx, cy), r, h in zip(world.cyl_centre[:12], world.cyl_radius[:12], world.cyl_height[:12], strict=True):
        origin = np.array([cx + r + 0.02, cy, min(1.0, h / 2)])
        target = np.column_stack([np.full(64 * 64, cx), cy + g.uniform(-r, r, 64 * 64),
                                  g.uniform(0, h, 64 * 64)]) - origin
        d = torch.as_tensor(target / np.linalg.norm(target, axis=1, keepdims=True), dtype=torch.float32)
        d = d.reshape(64, 64, 3)
        ok = torch.ones(d.shape[:2], dtype=torch.bool)
        fused = raycast.cast_tiles_fused(world, 0.0, origin, d, ok)
        _hits_equal(fused, raycast.cast_tiles_torch(world, 0.0, origin, d, ok))
        assert (fused.prim > B).float().mean() > 0.9  # the pole in front of it
