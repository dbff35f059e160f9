"""Vectorised ray casting against the street world, in torch, on CPU or GPU.

Rays come as a 2-D grid ``(h, w, 3)`` of unit directions in the world frame, from one origin: a camera
or LiDAR centre. The grid is cut into ``tile × tile`` blocks. Each block's rays fit in a cone, given by
an axis and a half-angle. Each primitive fits in a bounding sphere. A primitive is intersected only with
the blocks whose cone meets its sphere, and that the ground does not hide first. The result is exact:
the culling is conservative. The work scales with what each primitive covers, not with rays × primitives.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
import torch

from .world import World

EPS_T = 1e-4


@dataclass
class Hits:
    """Per ray, with shapes ``(h, w)`` or ``(h, w, 3)``:

    - ``distance`` along the unit ray, ``inf`` on a miss;
    - ``prim``: −1 miss, 0 ground, 1..B boxes, B+1..B+C cylinders;
    - ``normal``, in the world frame;
    - ``local``: the hit point in the primitive's own frame. Its origin is a box's corner ``lo``, or a
      cylinder's base centre. For the ground it is world coordinates.
    """

    distance: torch.Tensor
    prim: torch.Tensor
    normal: torch.Tensor
    local: torch.Tensor


def tiles(x: torch.Tensor, tile: int, fill: float | bool) -> torch.Tensor:
    """``(h, w, ...)`` -> ``(T, tile·tile, ...)``, padded with ``fill``."""
    h, w = x.shape[:2]
    H, W = -(-h // tile) * tile, -(-w // tile) * tile
    rest = x.shape[2:]
    pad = torch.full((H, W, *rest), fill, dtype=x.dtype, device=x.device)
    pad[:h, :w] = x
    pad = pad.reshape(H // tile, tile, W // tile, tile, *rest).transpose(1, 2)
    return pad.reshape((H // tile) * (W // tile), tile * tile, *rest)


def untile(x: torch.Tensor, h: int, w: int, tile: int) -> torch.Tensor:
    H, W = -(-h // tile) * tile, -(-w // tile) * tile
    rest = x.shape[2:]
    x = x.reshape(H // tile, W // tile, tile, tile, *rest).transpose(1, 2).reshape(H, W, *rest)
    return x[:h, :w]


#: margins of the packet–box test (metres, direction units): far wider than float32 rounding, so that
#: the test never drops a box that the exact per-ray test would hit
BOX_MARGIN, DIR_MARGIN = 1e-3, 1e-6


def packet_bounds(d: torch.Tensor, ok: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
    """Per tile, the box of its valid ray directions: min ``(T, 3)`` and max ``(T, 3)``, float64.

    An empty tile has min +inf and max −inf.
    """
    inf = torch.tensor(math.inf, dtype=d.dtype, device=d.device)
    m = ok[..., None]
    # the bounds of float32 values are float32 values: reduce first, widen after (the same numbers)
    return torch.where(m, d, inf).amin(1).double(), torch.where(m, d, -inf).amax(1).double()


def packet_box_near(dn: torch.Tensor, dx: torch.Tensor, lo: torch.Tensor, hi: torch.Tensor) -> torch.Tensor:
    """A lower bound on the distance at which any ray of a packet meets a box, per pair. ``(N,)`` float64.

    ``dn`` and ``dx`` ``(N, 3)`` are the packet's direction bounds, as ``packet_bounds`` gives them. ``lo``
    and ``hi`` ``(N, 3)`` are the box corners relative to the rays' origin. The bound is ``inf`` where no ray
    of the packet can meet the box.

    It is interval arithmetic. A unit ray ``t·d`` with ``d`` in ``[dn, dx]`` per axis lies in the box at
    ``t`` only if ``t·dn <= hi`` and ``t·dx >= lo`` on every axis. Each is a bound on ``t`` from below or
    above. The box is grown by ``BOX_MARGIN`` and the directions by ``DIR_MARGIN``, so that rounding never
    drops a hit.
    """
    dn, dx = dn - DIR_MARGIN, dx + DIR_MARGIN
    lo, hi = lo - BOX_MARGIN, hi + BOX_MARGIN
    inf = torch.full_like(dn, math.inf)
    zero = torch.zeros_like(dn)
    # t·dn <= hi: from above when dn > 0; from below when hi < 0 (then only dn < 0 can reach it)
    exit1 = torch.where(dn > 0, hi / dn, inf)
    enter1 = torch.where(hi < 0, torch.where(dn < 0, hi / dn, inf), zero)
    # t·dx >= lo: from above when dx < 0; from below when lo > 0 (then only dx > 0 can reach it)
    exit2 = torch.where(dx < 0, lo / dx, inf)
    enter2 = torch.where(lo > 0, torch.where(dx > 0, lo / dx, inf), zero)
    enter = torch.maximum(enter1, enter2).amax(-1)
    leave = torch.minimum(exit1, exit2).amin(-1)
    return torch.where((enter <= leave) & (leave > 0), enter, torch.full_like(enter, math.inf))


def nearest_face_normal(lb: torch.Tensor, size: torch.Tensor) -> torch.Tensor:
    """The outward normal ``(N, 3)`` of the face of a box nearest to each point.

    ``lb`` ``(N, 3)`` is the point relative to the box's ``lo`` corner. ``size`` ``(N, 3)`` is the box's
    extent. The faces are taken in the order x−, y−, z−, x+, y+, z+, at distances ``|lb|``, then
    ``|size − lb|``. The first of equal distances wins, as ``argmin`` over the six gives. It is worked out
    column by column on contiguous ``(N,)`` arrays.
    """
    lo_t, hi_t = lb.T.contiguous(), (size - lb).T.contiguous()
    lo_t.abs_()
    hi_t.abs_()
    best, face = lo_t[0], torch.zeros(lb.shape[0], dtype=torch.int64, device=lb.device)
    for k, dist in enumerate((lo_t[1], lo_t[2], hi_t[0], hi_t[1], hi_t[2]), start=1):
        nearer = dist < best
        best = torch.where(nearer, dist, best)
        face.masked_fill_(nearer, k)
    sign = torch.where(face >= 3, 1.0, -1.0).to(lb.dtype)
    return torch.zeros_like(lb).scatter_(-1, (face % 3)[:, None], sign[:, None])


def cast(world: World, time: float, origin: np.ndarray, rays: torch.Tensor, valid: torch.Tensor,
         tile: int = 8) -> Hits:
    """The nearest hit of every ray.

    ``origin`` ``(3,)`` is in world metres. ``rays`` ``(h, w, 3)`` are unit, in the world frame. ``valid``
    ``(h, w)`` is bool: invalid rays miss.
    """
    return cast_many(world, time, origin, [(rays, valid)], tile)[0]


def cast_tiles_parts(world: World, time: float, origin: np.ndarray, d: torch.Tensor, ok: torch.Tensor,
                     threads: int = 1, then: Callable[[Hits], torch.Tensor] | None = None
                     ) -> tuple[Hits, torch.Tensor | None]:
    """``cast_tiles`` on ``threads`` strided parts of the tiles at once, as in ``parallel``. The hits equal one call's.

    ``then(hits)`` -> ``(t, K, C)`` gives per-ray values, an albedo say. It is computed for each part on its
    thread. Returns the Hits, ``(T, K)`` or ``(T, K, 3)``, and the assembled ``then`` values ``(T, K, C)``
    or None.
    """
    from .parallel import run_parts, strided_parts

    if threads <= 1:
        hits = cast_tiles(world, time, origin, d, ok)
        return hits, (then(hits) if then is not None else None)
    parts = strided_parts(d.shape[0], threads, d.device)

    def one(idx: torch.Tensor) -> tuple[Hits, torch.Tensor | None]:
        h = cast_tiles(world, time, origin, d.index_select(0, idx), ok.index_select(0, idx))
        return h, (then(h) if then is not None else None)

    done = run_parts(one, parts, threads)
    T, K = ok.shape

    def gather(pick, trail, dtype) -> torch.Tensor:
        out = torch.empty((T, K, *trail), dtype=dtype, device=d.device)
        for idx, res in zip(parts, done, strict=True):
            out.index_copy_(0, idx, pick(res))
        return out

    hits = Hits(distance=gather(lambda r: r[0].distance, (), d.dtype),
                prim=gather(lambda r: r[0].prim, (), torch.int64),
                normal=gather(lambda r: r[0].normal, (3,), d.dtype),
                local=gather(lambda r: r[0].local, (3,), d.dtype))
    extra = None
    if then is not None:
        first = done[0][1]
        extra = gather(lambda r: r[1], tuple(first.shape[2:]), first.dtype)
    return hits, extra


def cast_many(world: World, time: float, origin: np.ndarray,
              grids: list[tuple[torch.Tensor, torch.Tensor]], tile: int = 8) -> list[Hits]:
    """``cast`` for several ray grids from one origin in one pass: one loop over the primitives."""
    parts = [(tiles(r, tile, 0.0), tiles(v, tile, False)) for r, v in grids]
    hits = cast_tiles(world, time, origin, torch.cat([p[0] for p in parts]), torch.cat([p[1] for p in parts]))
    out, start = [], 0
    for (tiles_d, _), (_, v) in zip(parts, grids, strict=True):
        h, w = v.shape
        sl = slice(start, start + tiles_d.shape[0])
        start = sl.stop
        out.append(Hits(*(untile(x[sl], h, w, tile) for x in (hits.distance, hits.prim, hits.normal,
                                                                  hits.local))))
    return out


def cast_tiles(world: World, time: float, origin: np.ndarray, d: torch.Tensor, ok: torch.Tensor) -> Hits:
    """The caster itself, on rays already cut into tiles. Returns Hits of shape ``(T, K)`` or ``(T, K, 3)``.

    ``d`` ``(T, K, 3)`` are unit world-frame rays. ``ok`` ``(T, K)`` is valid. ``tiles`` and ``untile`` map
    to and from grids. On the CPU in float32 the fused kernel computes it, ``kernels.cast_kernel``, with
    the same numbers.
    """
    from . import kernels

    if kernels.fits(d):
        return cast_tiles_fused(world, time, origin, d, ok)
    return cast_tiles_torch(world, time, origin, d, ok)


def _primitives(world: World, time: float, origin: np.ndarray) -> tuple:
    """Boxes at ``time`` and the bounding geometry of every primitive relative to ``origin``, float64.

    The boxes are lo and hi ``(B, 3)``, in world coordinates. The bounding spheres of the boxes and the
    cylinders are centres ``(P, 3)`` and radii ``(P,)``. Their boxes are lo and hi ``(P, 3)``.
    """
    lo, hi = world.boxes_at(time)
    C = len(world.cyl_radius)
    centres = np.concatenate([(lo + hi) / 2, np.column_stack(
        [world.cyl_centre, world.cyl_height / 2]).reshape(-1, 3)]) - origin
    radii = np.concatenate([np.linalg.norm(hi - lo, axis=1) / 2,
                            np.sqrt(world.cyl_radius ** 2 + world.cyl_height ** 2 / 4)])
    box_lo = np.concatenate([lo, np.column_stack([world.cyl_centre - world.cyl_radius[:, None],
                                                  np.zeros(C)]).reshape(-1, 3)]) - origin
    box_hi = np.concatenate([hi, np.column_stack([world.cyl_centre + world.cyl_radius[:, None],
                                                  world.cyl_height]).reshape(-1, 3)]) - origin
    return lo, hi, centres, radii, box_lo, box_hi


def cast_tiles_fused(world: World, time: float, origin: np.ndarray, d: torch.Tensor, ok: torch.Tensor) -> Hits:
    """``cast_tiles_torch``'s hits from ``kernels.cast_kernel``, on the CPU in float32."""
    from . import kernels

    origin = np.asarray(origin, dtype=np.float64)
    T, K = ok.shape
    lo, hi, centres, radii, box_lo, box_hi = _primitives(world, time, origin)
    f = np.float32
    # the near order exactly as cast_tiles_torch computes it (float32 distances): it decides exact ties
    dist32 = np.asarray(torch.as_tensor(centres, dtype=torch.float32).norm(dim=-1)) if len(radii) else np.zeros(0)
    near_np = dist32 - radii
    order = np.argsort(near_np).astype(np.int64)
    dist = np.linalg.norm(centres, axis=1)
    chat = centres / np.maximum(dist, 1e-9)[:, None]
    gamma = np.arcsin(np.minimum(radii / np.maximum(dist, 1e-9), 1.0))
    cyl_xy = (world.cyl_centre - origin[:2]).reshape(-1, 2)
    cyl_q = [cx * cx + cy * cy - float(r) ** 2 for (cx, cy), r in zip(cyl_xy.tolist(), world.cyl_radius, strict=True)]
    anchors = np.zeros((1 + len(radii), 3))
    anchors[1:1 + len(lo)] = lo
    anchors[1 + len(lo):, :2] = world.cyl_centre
    best = torch.empty((T, K), dtype=torch.float32)
    prim = torch.empty((T, K), dtype=torch.int64)
    normal = torch.empty((T, K, 3), dtype=torch.float32)
    local = torch.empty((T, K, 3), dtype=torch.float32)
    kernels.cast_kernel(
        d.contiguous().numpy(), ok.contiguous().numpy(), f(origin[2]), bool(origin[2] > 0), order, near_np,
        chat, gamma, dist <= radii, box_lo, box_hi, (lo - origin).astype(f), (hi - origin).astype(f),
        cyl_xy.astype(f), np.asarray(cyl_q, f), np.asarray(world.cyl_height, f), (origin - anchors).astype(f),
        (hi - lo).astype(f).reshape(-1, 3), np.asarray(world.cyl_radius, f),
        best.numpy(), prim.numpy(), normal.numpy(), local.numpy())
    return Hits(distance=best, prim=prim, normal=normal, local=local)


def cast_tiles_torch(world: World, time: float, origin: np.ndarray, d: torch.Tensor, ok: torch.Tensor) -> Hits:
    """``cast_tiles`` in torch, on any device and dtype. It is the reference for the fused kernel."""
    dev, dt = d.device, d.dtype
    origin = np.asarray(origin, dtype=np.float64)
    T, K = ok.shape
    inf = torch.tensor(math.inf, dtype=dt, device=dev)

    # ground plane z = 0; invalid rays start at distance 0 so that nothing ever "hits" them
    dz = d[..., 2]
    tg = (-float(origin[2])) / torch.where(dz < -1e-9, dz, torch.full_like(dz, -1e-9))
    hit_g = ok & (dz < -1e-9) & bool(origin[2] > 0)
    zero = torch.zeros((), dtype=dt, device=dev)
    best = torch.where(hit_g, tg, torch.where(ok, inf, zero))
    prim = torch.where(hit_g, 0, -1).to(torch.int64)

    # tile cones
    axis = (d * ok[..., None]).sum(1)
    n_ok = ok.sum(1)
    axis = axis / axis.norm(dim=-1, keepdim=True).clamp_min(1e-12)
    cosang = torch.where(ok, (d * axis[:, None, :]).sum(-1), torch.ones((), dtype=dt, device=dev))
    alpha = torch.arccos(cosang.min(1).values.clamp(-1, 1))  # (T,)
    tile_far = best.amax(1)  # the farthest surface hit so far in each tile: farther primitives are hidden
    live = n_ok > 0

    lo, hi, centres, radii, box_lo, box_hi = _primitives(world, time, origin)
    B, C = len(lo), len(world.cyl_radius)
    if B + C:
        c = torch.as_tensor(centres, dtype=dt, device=dev)
        r = torch.as_tensor(radii, dtype=dt, device=dev)
        dist = c.norm(dim=-1)
        chat = c / dist.clamp_min(1e-9)[:, None]
        # (T, P) angles: element-wise (no BLAS call, so no OpenMP team from a worker thread); only culls
        cos_b = axis[:, :1] * chat[:, 0] + axis[:, 1:2] * chat[:, 1] + axis[:, 2:] * chat[:, 2]
        beta = torch.arccos(cos_b.clamp(-1, 1))
        gamma = torch.arcsin((r / dist.clamp_min(1e-9)).clamp(max=1.0))
        inside = dist <= r
        cand = (inside[None, :] | (beta <= alpha[:, None] + gamma[None, :] + 1e-3))
        cand &= live[:, None]
        near_np = np.asarray(dist.cpu()) - radii
        order = np.argsort(near_np)  # near first, so that near surfaces hide far primitives
        # per (tile, primitive) candidate: a lower bound on where any of the tile's rays can meet the
        # primitive's box (packet–box interval test), tighter than the bounding sphere's near distance
        ti, pj = torch.nonzero(cand, as_tuple=True)
        dn, dx = packet_bounds(d, ok)
        f64 = dict(dtype=torch.float64, device=dev)
        near_pair = packet_box_near(dn[ti], dx[ti], torch.as_tensor(box_lo, **f64)[pj],
                                    torch.as_tensor(box_hi, **f64)[pj])
        near_pair = torch.maximum(near_pair, torch.as_tensor(near_np, **f64)[pj])
        keep = torch.isfinite(near_pair)
        ti, pj, near_pair = ti[keep], pj[keep], near_pair[keep].to(dt)
        by_prim = torch.argsort(pj, stable=True)
        ti, near_pair = ti[by_prim], near_pair[by_prim]
        counts = torch.bincount(pj, minlength=B + C).tolist()
        starts = np.concatenate([[0], np.cumsum(counts)]).tolist()
        d3 = d.permute(2, 0, 1).contiguous()  # (3, T, K): per-axis planes gather fast
        inv3 = torch.where(d3.abs() < 1e-12, torch.full_like(d3, 1e-12), d3).reciprocal_()
        lo3 = torch.as_tensor(lo - origin, dtype=dt, device=dev).reshape(-1, 3, 1, 1)
        hi3 = torch.as_tensor(hi - origin, dtype=dt, device=dev).reshape(-1, 3, 1, 1)
        cyl_c = (world.cyl_centre - origin[:2]).reshape(-1, 2).tolist()
        oz = float(origin[2])
        for j in order.tolist():
            if counts[j] == 0:
                continue
            idx = ti[starts[j]:starts[j + 1]]
            idx = idx[tile_far.index_select(0, idx) > near_pair[starts[j]:starts[j + 1]]]  # hidden: already hit
            if idx.numel() == 0:
                continue
            if j < B:
                g = inv3.index_select(1, idx)  # (3, n, K)
                t1, t2 = g * lo3[j], g * hi3[j]
                tn, tx = torch.minimum(t1, t2), torch.maximum(t1, t2)
                t = torch.maximum(torch.maximum(tn[0], tn[1]), tn[2])
                tf = torch.minimum(torch.minimum(tx[0], tx[1]), tx[2])
                hit = (t <= tf) & (t > EPS_T)
            else:
                dx, dy, dz3 = d3.index_select(1, idx).unbind(0)
                cx, cy = cyl_c[j - B]
                rad, height = float(world.cyl_radius[j - B]), float(world.cyl_height[j - B])
                a = dx * dx + dy * dy
                b = dx * cx + dy * cy
                disc = b * b - a * (cx * cx + cy * cy - rad * rad)
                # the square root correctly rounded (torch's float32 sqrt is not, on every vector unit alike)
                t = (b - disc.clamp_min(0).double().sqrt().to(dt)) / a.clamp_min(1e-12)
                z = oz + t * dz3
                hit = (disc > 0) & (a > 1e-12) & (t > EPS_T) & (z >= 0) & (z <= height)
            cur = best.index_select(0, idx)
            better = hit & (t < cur)
            nb = torch.where(better, t, cur)
            best.index_copy_(0, idx, nb)
            prim.index_copy_(0, idx, torch.where(better, j + 1, prim.index_select(0, idx)))
            tile_far.index_copy_(0, idx, nb.amax(1))

    best = torch.where(ok, best, inf)
    prim = torch.where(ok, prim, -1)
    # local coordinates: hit − anchor (anchor: 0 for ground, box lo, cylinder base centre)
    anchors = np.zeros((1 + B + C, 3))
    anchors[1:1 + B] = lo
    anchors[1 + B:, :2] = world.cyl_centre
    shift = torch.as_tensor(origin - anchors, dtype=dt, device=dev)  # (P + 1, 3)
    pc = prim.clamp_min(0)
    flat = pc.reshape(-1)

    def per_prim(table: torch.Tensor) -> torch.Tensor:  # table (P + 1, ...) -> per ray (T, K, ...)
        return table.index_select(0, flat).reshape(*pc.shape, *table.shape[1:])

    tt = torch.where(torch.isfinite(best), best, zero)
    local = tt[..., None] * d + per_prim(shift)
    # normals: the ground's is +z; a box's is that of the face the hit lies on; a cylinder's radial
    # normals (worked out on each kind's own hits only): the ground's is +z; a box's is that of the face
    # the hit lies on; a cylinder's radial
    normal = torch.zeros_like(local)
    normal[..., 2] = (prim == 0).to(dt)
    flat_n, flat_l = normal.view(-1, 3), local.reshape(-1, 3)
    if B:
        bi = torch.nonzero((flat >= 1) & (flat <= B)).squeeze(1)
        size = torch.as_tensor(hi - lo, dtype=dt, device=dev).index_select(0, flat.index_select(0, bi) - 1)
        lb = flat_l.index_select(0, bi)
        flat_n.index_copy_(0, bi, nearest_face_normal(lb, size))
    if C:
        ci = torch.nonzero(flat > B).squeeze(1)
        rad = torch.as_tensor(world.cyl_radius, dtype=dt, device=dev).index_select(0, flat.index_select(0, ci) - 1 - B)
        lc = flat_l.index_select(0, ci)
        flat_n.index_copy_(0, ci, torch.stack([lc[:, 0] / rad, lc[:, 1] / rad, torch.zeros_like(rad)], -1))
    return Hits(distance=best, prim=prim, normal=normal, local=local)
