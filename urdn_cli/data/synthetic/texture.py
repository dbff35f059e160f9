"""Procedural textures and Lambertian shading, constant in time, so photometric consistency holds.

``Colour = albedo(material, primitive-local coordinates) × (ambient + sun · max(0, n·s))``. Albedos are
multi-octave hashed value noise. Its several frequencies give texture at every scale. Each material
adds structure: asphalt with lane markings, paving slabs, brick façades with windows, cars with dark
windows, poles, clutter, yards. The sky, a miss, depends on the ray direction only.
"""

from __future__ import annotations

import numpy as np
import torch

from .world import LANE_HALF, MATERIALS, ROAD_HALF_WIDTH, World

SUN = np.array([0.45, 0.3, 0.84]) / np.linalg.norm([0.45, 0.3, 0.84])
AMBIENT = 0.45


_TABLE: dict = {}


def _table(device) -> torch.Tensor:
    """65 536 fixed pseudo-random values in ``[0, 1)``, the same on every run and device."""
    key = str(device)
    if key not in _TABLE:
        g = torch.Generator().manual_seed(20240607)
        _TABLE[key] = torch.rand(1 << 16, generator=g).to(device)
    return _TABLE[key]


#: the lattice hash: corner (i, j) of a cell, seed s -> table index (i·1619 + j·31337 + s·6971) & 0xFFFF
HASH_X, HASH_Y, HASH_SEED, HASH_MASK = 1619, 31337, 6971, 0xFFFF


def seed_hash(seed: torch.Tensor) -> torch.Tensor:
    """The seed's term of the lattice hash, int32, wrapping. Only the low 16 bits are used."""
    return seed.to(torch.int32) * HASH_SEED


def value_noise(x: torch.Tensor, y: torch.Tensor, seed: torch.Tensor, hashed: torch.Tensor | None = None
                ) -> torch.Tensor:
    """Smooth value noise in ``[0, 1)``, of ``x``'s shape: lattice values from a hashed table, smoothstep-interpolated.

    ``hashed`` is ``seed_hash(seed)``, when the caller has it already. Every step runs in place on one of a
    few temporaries. A frame calls this some thirty times, on arrays of a few hundred thousand values.
    Each step is the same IEEE operation, in the same order, as the plain formula ``a + (b − a)·tx`` and
    so on. So the values are the same bit for bit.
    """
    fx, fy = torch.floor(x), torch.floor(y)
    tx, ty = x - fx, y - fy
    for t in (tx, ty):  # t·t·(3 − 2t)
        w = t * -2.0
        w.add_(3.0)
        t.mul_(t).mul_(w)
    h = fx.to(torch.int32).mul_(HASH_X)
    h.add_(fy.to(torch.int32).mul_(HASH_Y)).add_(seed_hash(seed) if hashed is None else hashed)
    tab = _table(x.device)
    # int32 gathers (index_select takes them as they are): the same values as ``tab[index.long()]``
    a, b, c, d = (tab.index_select(0, torch.bitwise_and(h + k if k else h, HASH_MASK).reshape(-1)).reshape(h.shape)
                  for k in (0, HASH_X, HASH_Y, HASH_X + HASH_Y))
    ab = b.sub_(a).mul_(tx).add_(a)
    return d.sub_(c).mul_(tx).add_(c).sub_(ab).mul_(ty).add_(ab)


def fbm(x: torch.Tensor, y: torch.Tensor, seed: torch.Tensor, base: float, octaves: int = 5) -> torch.Tensor:
    """The sum of value noise at ``base``·2^k cycles per metre, amplitudes 2^−k, normalised to ``[0, 1)``."""
    out = torch.zeros_like(x)
    amp, total, f = 1.0, 0.0, base
    hashed = seed_hash(seed)
    for k in range(octaves):  # octave k's seed is seed + 101·k: its hash term, added (wrapping) in int32
        out.add_(value_noise(x * f, y * f, seed, hashed + 101 * k * HASH_SEED if k else hashed).mul_(amp))
        total += amp
        amp *= 0.55
        f *= 2.0
    return out.div_(total)


def _face_uv(local: torch.Tensor, normal: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
    """In-plane coordinates of a hit: horizontal along the face and height for walls; x and y for tops."""
    nz = normal[..., 2].abs() > 0.5
    nx = normal[..., 0].abs() > 0.5
    u = torch.where(nz, local[..., 0], torch.where(nx, local[..., 1], local[..., 0]))
    v = torch.where(nz, local[..., 1], local[..., 2])
    return u, v


def sky(rays: torch.Tensor) -> torch.Tensor:
    """Sky colour from the ray direction, ``(N, 3) -> (N, 3)``."""
    up = rays[..., 2:3].clamp(0, 1)
    horizon = torch.tensor([0.78, 0.84, 0.9], dtype=rays.dtype, device=rays.device)
    zenith = torch.tensor([0.32, 0.5, 0.82], dtype=rays.dtype, device=rays.device)
    return horizon + (zenith - horizon) * up.sqrt()


def _prim_tables(world: World) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Per primitive, ground first, then boxes and cylinders: material, base colour and texture seed.

    Material is ``(P+1,)`` int64, base colour ``(P+1, 3)`` float64 and texture seed ``(P+1,)`` int64.
    """
    mats = np.concatenate([[MATERIALS["ground"]], world.box_material, world.cyl_material]).astype(np.int64)
    cols = np.concatenate([[[0.3, 0.3, 0.3]], world.box_colour.reshape(-1, 3), world.cyl_colour.reshape(-1, 3)])
    seeds = np.concatenate([[world.seed * 7 + 3], world.box_seed, world.cyl_seed]).astype(np.int64) % (1 << 20)
    return mats, cols, seeds


def _octaves(n: int) -> tuple[np.ndarray, np.float32]:
    """``fbm``'s amplitudes over ``n`` octaves and their sum, rounded to float32 as torch rounds them."""
    amps, amp = [], 1.0
    for _ in range(n):
        amps.append(amp)
        amp *= 0.55
    return np.asarray(amps, np.float32), np.float32(sum(amps))


def albedo(world: World, prim: torch.Tensor, normal: torch.Tensor, local: torch.Tensor) -> torch.Tensor:
    """Albedo ``(N, 3)`` of hits, given ``prim`` ``(N,)``, ``normal`` ``(N, 3)`` and ``local`` ``(N, 3)``.

    They are as in raycast.Hits. On the CPU in float32 the fused kernel computes it,
    ``kernels.albedo_kernel``, with the same numbers.
    """
    from . import kernels

    if kernels.fits(local):
        return albedo_fused(world, prim, normal, local)
    return albedo_torch(world, prim, normal, local)


def albedo_fused(world: World, prim: torch.Tensor, normal: torch.Tensor, local: torch.Tensor) -> torch.Tensor:
    """``albedo_torch``'s numbers from ``kernels.albedo_kernel``, on the CPU in float32."""
    from . import kernels

    mats, cols, seeds = _prim_tables(world)
    amps, total5 = _octaves(5)
    total4 = _octaves(4)[1]
    out = torch.empty((prim.shape[0], 3), dtype=torch.float32)
    kernels.albedo_kernel(prim.contiguous().numpy(), normal.contiguous().numpy(), local.contiguous().numpy(),
                          mats, cols.astype(np.float32), seeds, _table("cpu").numpy(), amps,
                          np.array([total5, total4], np.float32), out.numpy())
    return out


def albedo_torch(world: World, prim: torch.Tensor, normal: torch.Tensor, local: torch.Tensor) -> torch.Tensor:
    """``albedo`` in torch, on any device and dtype. It is the reference for the fused kernel."""
    dev, dt = local.device, local.dtype
    mats, cols, seeds = _prim_tables(world)
    p = prim.clamp_min(0)
    mat_all = torch.as_tensor(mats, device=dev).index_select(0, p)
    # group the hits by material (one sort) so that each material works on contiguous slices
    perm = torch.sort(mat_all.to(torch.int16), stable=False).indices  # small keys: a fast sort
    counts = torch.bincount(mat_all, minlength=len(MATERIALS)).tolist()
    p = p.index_select(0, perm)
    normal, local = normal.index_select(0, perm), local.index_select(0, perm)
    base = torch.as_tensor(cols, dtype=dt, device=dev).index_select(0, p)
    seed = torch.as_tensor(seeds, device=dev).index_select(0, p)
    out = torch.zeros_like(local)
    u, v = _face_uv(local, normal)
    bounds = np.concatenate([[0], np.cumsum(counts)]).tolist()

    def group(name: str) -> slice:
        k = MATERIALS[name]
        return slice(bounds[k], bounds[k + 1])

    m = group("ground")
    if m.stop > m.start:
        x, y, s = local[m, 0], local[m, 1], seed[m]
        n = fbm(x, y, s, 0.5, 5)
        grit = value_noise(x * 23.0, y * 23.0, s + 31)
        patch = value_noise(x * 0.15, y * 0.15, s + 7)
        ay = y.abs()
        asphalt = 0.13 + 0.32 * n + 0.06 * grit + 0.08 * (patch > 0.6).to(dt)
        g = torch.stack([asphalt, asphalt, asphalt * 1.04], -1)
        dash = (torch.remainder(x, 9.0) < 3.0) & (ay < 0.075)
        edge = ((ay - LANE_HALF).abs() < 0.075)
        park = (ay > LANE_HALF) & (ay <= ROAD_HALF_WIDTH)
        g = torch.where(park[:, None], g * torch.tensor([1.1, 1.05, 1.0], dtype=dt, device=dev), g)
        paint = (0.75 + 0.15 * n)[:, None].expand(-1, 3)
        g = torch.where((dash | edge)[:, None], paint, g)
        yard = ay > ROAD_HALF_WIDTH
        grass = torch.stack([0.18 + 0.2 * n, 0.3 + 0.25 * n, 0.12 + 0.1 * n], -1)
        g = torch.where(yard[:, None], grass, g)
        out[m] = g
    m = group("pavement")
    if m.stop > m.start:
        uu, vv, s = u[m], v[m], seed[m]
        n = fbm(uu, vv, s, 0.8, 5)
        joint = ((torch.remainder(uu, 0.6) < 0.03) | (torch.remainder(vv, 0.6) < 0.03)).to(dt)
        slab = value_noise(torch.floor(uu / 0.6), torch.floor(vv / 0.6), s + 17)
        out[m] = base[m] * ((0.7 + 0.35 * n + 0.15 * slab) * (1 - 0.35 * joint))[:, None]
    m = group("facade")
    if m.stop > m.start:
        uu, vv, s = u[m], v[m], seed[m]
        n = fbm(uu, vv, s, 0.5, 5)
        row = torch.floor(vv / 0.3)
        brick_u = uu + 0.3 * torch.remainder(row, 2)
        mortar = ((torch.remainder(vv, 0.3) < 0.03) | (torch.remainder(brick_u, 0.6) < 0.03)).to(dt)
        brick = value_noise(torch.floor(brick_u / 0.6), row, s + 5)
        wall = base[m] * ((0.65 + 0.3 * n + 0.2 * brick) * (1 - 0.3 * mortar))[:, None]
        fu, fv = torch.remainder(uu, 3.0), torch.remainder(vv, 3.2)
        window = (fu > 0.7) & (fu < 2.3) & (fv > 0.9) & (fv < 2.6) & (vv > 0.5)
        lit = value_noise(torch.floor(uu / 3.0), torch.floor(vv / 3.2), s + 9)
        glass = torch.stack([0.08 + 0.2 * lit * n, 0.1 + 0.2 * lit * n, 0.14 + 0.22 * lit], -1)
        frame = window & ((fu < 0.8) | (fu > 2.2) | (fv < 1.0) | (fv > 2.5) | ((fu - 1.5).abs() < 0.05))
        glass = torch.where(frame[:, None], torch.full_like(glass, 0.85), glass)
        vert = normal[m, 2].abs() < 0.5
        out[m] = torch.where((window & vert)[:, None], glass, wall)
    m = group("car")
    if m.stop > m.start:
        uu, vv, s, z = u[m], v[m], seed[m], local[m, 2]
        n = fbm(uu, vv, s, 1.5, 4)
        body = base[m] * (0.8 + 0.3 * n)[:, None]
        glass = torch.stack([0.06 + 0.1 * n, 0.07 + 0.1 * n, 0.09 + 0.1 * n], -1)
        side = normal[m, 2].abs() < 0.5
        wheel = (z < 0.3) & side
        win = (z > 1.0) & side & (torch.remainder(uu, 1.6) > 0.15)
        dark = torch.full_like(glass, 0.05) + 0.05 * n[:, None]
        out[m] = torch.where(win[:, None], glass, torch.where(wheel[:, None], dark, body))
    m = slice(group("pole").start, group("clutter").stop)
    if m.stop > m.start:
        uu, vv, s = u[m] + local[m, 0] + local[m, 1], v[m], seed[m]
        n = fbm(uu, vv, s, 2.0, 4)
        stripe = (torch.remainder(vv, 1.0) < 0.12).to(dt)
        out[m] = base[m] * (0.7 + 0.4 * n - 0.2 * stripe)[:, None]
    return torch.empty_like(out).index_copy_(0, perm, out.clamp(0, 1))


def shade(world: World, prim: torch.Tensor, normal: torch.Tensor, local: torch.Tensor,
          rays: torch.Tensor) -> torch.Tensor:
    """Colour ``(N, 3)`` in ``[0, 1]`` of hits, and sky for ``prim < 0``. ``rays`` ``(N, 3)`` are in the world frame."""
    idx = torch.nonzero(prim >= 0).squeeze(1)
    a = albedo(world, prim.index_select(0, idx), normal.index_select(0, idx), local.index_select(0, idx)) \
        if idx.numel() else None
    return light(prim, normal, rays, a)


def albedo_per_ray(world: World, prim: torch.Tensor, normal: torch.Tensor, local: torch.Tensor) -> torch.Tensor:
    """``albedo`` for rays of any shape, 0 on a miss.

    ``prim`` ``(...)``, ``normal`` and ``local`` ``(..., 3)`` -> ``(..., 3)``.
    """
    from . import kernels

    if kernels.fits(local):
        out = albedo_fused(world, prim.reshape(-1), normal.reshape(-1, 3), local.reshape(-1, 3))
        return out.reshape(*prim.shape, 3)
    flat = prim.reshape(-1)
    out = torch.zeros((flat.numel(), 3), dtype=local.dtype, device=local.device)
    idx = torch.nonzero(flat >= 0).squeeze(1)
    if idx.numel():
        out.index_copy_(0, idx, albedo(world, flat.index_select(0, idx), normal.reshape(-1, 3).index_select(0, idx),
                                       local.reshape(-1, 3).index_select(0, idx)))
    return out.reshape(*prim.shape, 3)


def light(prim: torch.Tensor, normal: torch.Tensor, rays: torch.Tensor,
          hit_albedo: torch.Tensor | None) -> torch.Tensor:
    """Colour ``(N, 3)`` in ``[0, 1]``: sky for ``prim < 0``, else the lit albedo.

    ``hit_albedo`` ``(n_hits, 3)`` is in ray order. It is lit by the sun, by Lambert, and by the ambient
    term. ``normal`` and ``rays`` ``(N, 3)`` are in the world frame.
    """
    hit = prim >= 0
    out = torch.empty_like(rays)
    miss = torch.nonzero(~hit).squeeze(1)
    out.index_copy_(0, miss, sky(rays.index_select(0, miss)))
    idx = torch.nonzero(hit).squeeze(1)
    if idx.numel():
        n = normal.index_select(0, idx)
        s = torch.as_tensor(SUN, dtype=rays.dtype, device=rays.device)
        lam = (n @ s).clamp_min(0)  # a BLAS product: its rounding depends on the array, so whole frames only
        out.index_copy_(0, idx, (hit_albedo * (AMBIENT + (1 - AMBIENT) * lam)[:, None] * 1.25).clamp(0, 1))
    return out
