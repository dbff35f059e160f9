"""The renderer's two hot loops as fused CPU kernels, in numba.

They are the per-primitive intersection loop of ``raycast.cast_tiles`` and the procedural albedo of
``texture.albedo``. Each kernel is the torch code it replaces, ray by ray. It uses the same float32
operations in the same order. Constants are rounded to float32 as torch rounds a Python scalar.
``remainder`` is computed as ATen computes it. There is no fused multiply-add and no fast-math. So the
numbers are the same bit for bit. The torch code stays the reference, and the path for other devices.
``tests/data/test_synth_kernels.py`` holds them equal. A kernel makes one pass over each ray's data
instead of some thirty full-array passes: no temporaries, no gathers of whole arrays. The kernels
release the GIL, ``nogil``. So the renderer's threads, ``parallel``, run them side by side. Without
numba, or on another device, the torch code runs.
"""

from __future__ import annotations

import numpy as np

try:  # an optional speed-up: the torch code computes the same numbers
    import numba

    AVAILABLE = True
except ImportError:  # pragma: no cover - exercised where numba is not installed
    numba = None
    AVAILABLE = False

f32 = np.float32

# texture constants (texture.py), rounded to float32 as torch rounds a Python scalar
HX, HY, HS, MASK = 1619, 31337, 6971, 0xFFFF
LANE_HALF_F, ROAD_HALF_F = f32(3.5), f32(5.5)
EPS_T_F = f32(1e-4)
TINY_F = f32(1e-12)


def fits(x) -> bool:
    """Whether the kernels take the torch tensor ``x``: numba is there and ``x`` is float32 on the CPU."""
    import torch

    return AVAILABLE and x.device.type == "cpu" and x.dtype == torch.float32


def _jit(fn):
    """``fn`` compiled by numba, its machine code cached on disk.

    The cache is ``$NUMBA_CACHE_DIR`` when set, else ``__pycache__`` beside this file, else
    ``~/.cache/numba``. docs/design.md lists it under Safety guarantees, Files outside the named outputs.
    Where none is writable, as with a read-only package and HOME, it compiles in each process instead,
    quietly. The numbers are the same.
    """
    if not AVAILABLE:
        return fn
    try:
        return numba.njit(cache=True, nogil=True, error_model="numpy")(fn)
    except RuntimeError as e:  # "cannot cache function ...: no locator available for file ..."
        if "cannot cache" not in str(e):
            raise
        return numba.njit(cache=False, nogil=True, error_model="numpy")(fn)


@_jit
def _rem(a, b):
    """``torch.remainder`` for float32, as ATen computes it: fmod, then ``+ b`` where the signs differ."""
    m = np.fmod(a, b)
    if m != 0 and ((b < 0) != (m < 0)):
        m = m + b
    return m


@_jit
def _smooth(t):
    """``t·t·(3 − 2t)`` as ``texture.value_noise`` computes it: ``(t·t)·(t·−2 + 3)``."""
    w = t * f32(-2.0) + f32(3.0)
    return (t * t) * w


@_jit
def _noise(x, y, hashed, tab):
    """``texture.value_noise`` of one point. ``hashed`` is the seed's hash term, int64, of which the low 16 bits are
    used.
    """
    fx, fy = np.floor(x), np.floor(y)
    tx, ty = _smooth(x - fx), _smooth(y - fy)
    h = np.int64(fx) * HX + np.int64(fy) * HY + hashed
    a = tab[h & MASK]
    b = tab[(h + HX) & MASK]
    c = tab[(h + HY) & MASK]
    d = tab[(h + HX + HY) & MASK]
    ab = (b - a) * tx + a
    return (((d - c) * tx + c) - ab) * ty + ab


@_jit
def _fbm(x, y, hashed, base, octaves, amps, total, tab):
    """``texture.fbm``: ``base``·2^k cycles per metre, amplitudes ``amps``, divided by ``total``.

    The factors ``base``·2^k, ``amps`` and ``total`` are float32.
    """
    out = f32(0.0)
    f = base
    for k in range(octaves):
        out = out + _noise(x * f, y * f, hashed + 101 * k * HS, tab) * amps[k]
        f = f * f32(2.0)
    return out / total


@_jit
def albedo_kernel(prim, normal, local, mats, cols, seeds, tab, amps, totals, out):
    """The albedo of each hit, written into ``out`` ``(N, 3)`` float32; 0 for a miss.

    ``prim`` is ``(N,)`` int64. ``normal`` and ``local`` are ``(N, 3)`` float32. Per primitive, ``mats``
    ``(P+1,)`` int64 is the material, ``cols`` ``(P+1, 3)`` float32 the base colour and ``seeds`` ``(P+1,)``
    int64 the seed. ``tab`` is the hash table. ``amps`` ``(5,)`` float32 holds the octave amplitudes.
    ``totals`` ``(2,)`` float32 holds their sums over 5 and 4 octaves. Materials are numbered as
    ``world.MATERIALS`` numbers them.
    """
    n_hits = prim.shape[0]
    for i in range(n_hits):
        p = prim[i]
        if p < 0:  # a miss (``albedo_per_ray``): 0
            out[i, 0] = out[i, 1] = out[i, 2] = f32(0.0)
            continue
        mat = mats[p]
        s = seeds[p]
        hs = np.int64(np.int32(s)) * HS  # seed_hash: int32 of the seed times 6971 (low bits are all that count)
        lx, ly, lz = local[i, 0], local[i, 1], local[i, 2]
        nx, nz = normal[i, 0], normal[i, 2]
        # _face_uv: (along the face, height) for walls, (x, y) for tops
        top = abs(nz) > f32(0.5)
        xface = abs(nx) > f32(0.5)
        u = lx if top else (ly if xface else lx)
        v = ly if top else lz
        r0 = r1 = r2 = f32(0.0)
        if mat == 1:  # ground
            n = _fbm(lx, ly, hs, f32(0.5), 5, amps, totals[0], tab)
            grit = _noise(lx * f32(23.0), ly * f32(23.0), (s + 31) * HS, tab)
            patch = _noise(lx * f32(0.15), ly * f32(0.15), (s + 7) * HS, tab)
            ay = abs(ly)
            asphalt = f32(0.13) + f32(0.32) * n + f32(0.06) * grit + f32(0.08) * (f32(1.0) if patch > f32(0.6)
                                                                                   else f32(0.0))
            r0, r1, r2 = asphalt, asphalt, asphalt * f32(1.04)
            dash = (_rem(lx, f32(9.0)) < f32(3.0)) and (ay < f32(0.075))
            edge = abs(ay - LANE_HALF_F) < f32(0.075)
            if (ay > LANE_HALF_F) and (ay <= ROAD_HALF_F):  # parking strip
                r0, r1, r2 = r0 * f32(1.1), r1 * f32(1.05), r2 * f32(1.0)
            if dash or edge:
                paint = f32(0.75) + f32(0.15) * n
                r0 = r1 = r2 = paint
            if ay > ROAD_HALF_F:  # yard
                r0, r1, r2 = f32(0.18) + f32(0.2) * n, f32(0.3) + f32(0.25) * n, f32(0.12) + f32(0.1) * n
        elif mat == 2:  # pavement
            n = _fbm(u, v, hs, f32(0.8), 5, amps, totals[0], tab)
            joint = f32(1.0) if (_rem(u, f32(0.6)) < f32(0.03)) or (_rem(v, f32(0.6)) < f32(0.03)) else f32(0.0)
            slab = _noise(np.floor(u / f32(0.6)), np.floor(v / f32(0.6)), (s + 17) * HS, tab)
            k = (f32(0.7) + f32(0.35) * n + f32(0.15) * slab) * (f32(1.0) - f32(0.35) * joint)
            r0, r1, r2 = cols[p, 0] * k, cols[p, 1] * k, cols[p, 2] * k
        elif mat == 3:  # facade
            n = _fbm(u, v, hs, f32(0.5), 5, amps, totals[0], tab)
            row = np.floor(v / f32(0.3))
            brick_u = u + f32(0.3) * _rem(row, f32(2.0))
            mortar = f32(1.0) if (_rem(v, f32(0.3)) < f32(0.03)) or (_rem(brick_u, f32(0.6)) < f32(0.03)) \
                else f32(0.0)
            brick = _noise(np.floor(brick_u / f32(0.6)), row, (s + 5) * HS, tab)
            k = (f32(0.65) + f32(0.3) * n + f32(0.2) * brick) * (f32(1.0) - f32(0.3) * mortar)
            r0, r1, r2 = cols[p, 0] * k, cols[p, 1] * k, cols[p, 2] * k
            fu, fv = _rem(u, f32(3.0)), _rem(v, f32(3.2))
            window = (fu > f32(0.7)) and (fu < f32(2.3)) and (fv > f32(0.9)) and (fv < f32(2.6)) and (v > f32(0.5))
            if window and abs(nz) < f32(0.5):
                frame = (fu < f32(0.8)) or (fu > f32(2.2)) or (fv < f32(1.0)) or (fv > f32(2.5)) \
                    or (abs(fu - f32(1.5)) < f32(0.05))
                if frame:
                    r0 = r1 = r2 = f32(0.85)
                else:
                    lit = _noise(np.floor(u / f32(3.0)), np.floor(v / f32(3.2)), (s + 9) * HS, tab)
                    r0 = f32(0.08) + f32(0.2) * lit * n
                    r1 = f32(0.1) + f32(0.2) * lit * n
                    r2 = f32(0.14) + f32(0.22) * lit
        elif mat == 4:  # car
            n = _fbm(u, v, hs, f32(1.5), 4, amps, totals[1], tab)
            side = abs(nz) < f32(0.5)
            if (lz > f32(1.0)) and side and (_rem(u, f32(1.6)) > f32(0.15)):  # windows
                r0, r1, r2 = f32(0.06) + f32(0.1) * n, f32(0.07) + f32(0.1) * n, f32(0.09) + f32(0.1) * n
            elif (lz < f32(0.3)) and side:  # wheels
                r0 = r1 = r2 = f32(0.05) + f32(0.05) * n
            else:
                k = f32(0.8) + f32(0.3) * n
                r0, r1, r2 = cols[p, 0] * k, cols[p, 1] * k, cols[p, 2] * k
        elif mat == 5 or mat == 6:  # pole, clutter
            uu = u + lx + ly
            n = _fbm(uu, v, hs, f32(2.0), 4, amps, totals[1], tab)
            stripe = f32(1.0) if _rem(v, f32(1.0)) < f32(0.12) else f32(0.0)
            k = f32(0.7) + f32(0.4) * n - f32(0.2) * stripe
            r0, r1, r2 = cols[p, 0] * k, cols[p, 1] * k, cols[p, 2] * k
        out[i, 0] = min(max(r0, f32(0.0)), f32(1.0))
        out[i, 1] = min(max(r1, f32(0.0)), f32(1.0))
        out[i, 2] = min(max(r2, f32(0.0)), f32(1.0))


@_jit
def _box_near(dn, dx, lo, hi):
    """``raycast.packet_box_near`` of one packet and box, in float64; ``inf`` where no ray can meet the box.

    ``dn`` and ``dx`` ``(3,)`` are the packet's direction bounds. ``lo`` and ``hi`` ``(3,)`` are the box,
    relative to the origin.
    """
    enter, leave = 0.0, np.inf
    for a in range(3):
        n, x = dn[a] - DIR_MARGIN, dx[a] + DIR_MARGIN
        lo_a, hi_a = lo[a] - BOX_MARGIN, hi[a] + BOX_MARGIN
        exit1 = hi_a / n if n > 0 else np.inf
        enter1 = (hi_a / n if n < 0 else np.inf) if hi_a < 0 else 0.0
        exit2 = lo_a / x if x < 0 else np.inf
        enter2 = (lo_a / x if x > 0 else np.inf) if lo_a > 0 else 0.0
        enter = max(enter, max(enter1, enter2))
        leave = min(leave, min(exit1, exit2))
    return enter if (enter <= leave and leave > 0) else np.inf


DIR_MARGIN, BOX_MARGIN = 1e-6, 1e-3  # raycast's margins of the packet–box test


@_jit
def cast_kernel(d, ok, oz, above, order, near_np, chat, gamma, inside, box_lo, box_hi, lo3, hi3,
                cyl_xy, cyl_q, cyl_h, shift, size3, cyl_r, best, prim, normal, local):
    """``raycast.cast_tiles`` on the CPU: the nearest hit of every ray, tile by tile.

    Rays: ``d`` ``(T, K, 3)`` unit rays and ``ok`` ``(T, K)`` valid. ``oz`` is the origin's height, in
    float32. ``above`` says whether it is above the ground.

    Per primitive, boxes then cylinders, P of them:

    - ``order`` ``(P,)``: near first;
    - ``near_np`` ``(P,)``: the bounding sphere's near distance, float64, as ``cast_tiles`` computes it;
    - ``chat`` ``(P, 3)``, ``gamma`` ``(P,)`` and ``inside`` ``(P,)``: its direction, angular radius and
      whether the origin is inside its sphere. They serve the cone test. The test is conservative, so
      its rounding changes which primitives are tried, never a hit;
    - ``box_lo`` and ``box_hi`` ``(P, 3)``: its box, float64;
    - ``shift`` ``(P+1, 3)``: origin − anchor, float32.

    Boxes: ``lo3`` and ``hi3`` ``(B, 3)``, and ``size3`` ``(B, 3)`` sizes. Cylinders: ``cyl_xy`` ``(C, 2)``,
    ``cyl_q`` ``(C,)`` ``|c|² − r²`` and ``cyl_r`` ``(C,)`` radii. All are float32. ``lo3``, ``hi3``,
    ``cyl_xy`` and ``cyl_q`` are relative to the origin.

    It writes ``best`` ``(T, K)``, the distance, inf for none. It writes ``prim`` ``(T, K)`` int64: −1
    none, 0 ground, 1.. primitives. It writes ``normal`` and ``local`` ``(T, K, 3)``. These are
    ``cast_tiles``' numbers, from the same float32 operations per ray.
    """
    T, K = ok.shape
    n_boxes = lo3.shape[0]
    cos_g, sin_g = np.cos(gamma), np.sin(gamma)
    neg_oz = -oz
    dn, dx, axis = np.empty(3), np.empty(3), np.empty(3)
    inv = np.empty((K, 3), np.float32)
    for t_i in range(T):
        # the ground plane z = 0, and the tile's cone and direction box
        far = f32(-np.inf)
        n_ok = 0
        axis[:] = 0.0
        dn[:] = np.inf
        dx[:] = -np.inf
        for k in range(K):
            dz = d[t_i, k, 2]
            if ok[t_i, k]:
                n_ok += 1
                for a in range(3):
                    v = np.float64(d[t_i, k, a])
                    axis[a] += v
                    dn[a] = min(dn[a], v)
                    dx[a] = max(dx[a], v)
                if dz < f32(-1e-9) and above:
                    best[t_i, k] = (f32(1.0) / dz) * neg_oz  # torch's scalar / tensor: reciprocal, then product
                    prim[t_i, k] = 0
                else:
                    best[t_i, k] = f32(np.inf)
                    prim[t_i, k] = -1
            else:
                best[t_i, k] = f32(0.0)
                prim[t_i, k] = -1
            far = max(far, best[t_i, k])
        if n_ok > 0:
            norm = max(np.sqrt(axis[0] ** 2 + axis[1] ** 2 + axis[2] ** 2), 1e-12)
            axis /= norm
            cos_min = 1.0
            for k in range(K):
                if ok[t_i, k]:
                    cos_min = min(cos_min, d[t_i, k, 0] * axis[0] + d[t_i, k, 1] * axis[1] + d[t_i, k, 2] * axis[2])
            # the cone test beta <= alpha + gamma + margin, as cos(beta) >= cos(alpha + margin + gamma)
            # (no arccos per pair: cos(a + g) = cos a cos g − sin a sin g, and every pair passes once
            # a + g reaches pi)
            a_m = np.arccos(max(-1.0, min(1.0, cos_min))) + 2e-3  # cast_tiles' margin is 1e-3
            cos_a, sin_a = np.cos(a_m), np.sin(a_m)
            for k in range(K):  # the guarded reciprocals of the box test
                for a in range(3):
                    g = d[t_i, k, a]
                    inv[k, a] = f32(1.0) / (TINY_F if abs(g) < TINY_F else g)
            for j in order:
                if not inside[j] and a_m + gamma[j] < np.pi:
                    cb = axis[0] * chat[j, 0] + axis[1] * chat[j, 1] + axis[2] * chat[j, 2]
                    if cb < cos_a * cos_g[j] - sin_a * sin_g[j] - 1e-9:
                        continue  # outside the tile's cone
                near = _box_near(dn, dx, box_lo[j], box_hi[j])
                if not np.isfinite(near):
                    continue
                near_f = f32(max(near, near_np[j]))
                if not far > near_f:  # hidden: every ray already hit something nearer
                    continue
                far = f32(-np.inf)
                for k in range(K):
                    if j < n_boxes:
                        g0, g1, g2 = inv[k, 0], inv[k, 1], inv[k, 2]
                        a0, b0 = g0 * lo3[j, 0], g0 * hi3[j, 0]
                        a1, b1 = g1 * lo3[j, 1], g1 * hi3[j, 1]
                        a2, b2 = g2 * lo3[j, 2], g2 * hi3[j, 2]
                        t = max(max(min(a0, b0), min(a1, b1)), min(a2, b2))
                        tf = min(min(max(a0, b0), max(a1, b1)), max(a2, b2))
                        hit = (t <= tf) and (t > EPS_T_F)
                    else:
                        m = j - n_boxes
                        ex, ey, ez = d[t_i, k, 0], d[t_i, k, 1], d[t_i, k, 2]
                        a = ex * ex + ey * ey
                        b = ex * cyl_xy[m, 0] + ey * cyl_xy[m, 1]
                        disc = b * b - a * cyl_q[m]
                        t = (b - np.sqrt(max(disc, f32(0.0)))) / max(a, TINY_F)
                        z = oz + t * ez
                        hit = (disc > 0) and (a > TINY_F) and (t > EPS_T_F) and (z >= 0) and (z <= cyl_h[m])
                    if hit and t < best[t_i, k]:
                        best[t_i, k] = t
                        prim[t_i, k] = j + 1
                    far = max(far, best[t_i, k])
        # hit points in the primitive's frame, and normals
        for k in range(K):
            if not ok[t_i, k]:
                best[t_i, k] = f32(np.inf)
                prim[t_i, k] = -1
            p = prim[t_i, k]
            tt = best[t_i, k] if np.isfinite(best[t_i, k]) else f32(0.0)
            q = max(p, 0)
            for a in range(3):
                local[t_i, k, a] = tt * d[t_i, k, a] + shift[q, a]
                normal[t_i, k, a] = f32(0.0)
            if p == 0:
                normal[t_i, k, 2] = f32(1.0)
            elif 1 <= p <= n_boxes:  # the face nearest the hit: x−, y−, z−, x+, y+, z+, the first of ties
                face = 0
                near_d = abs(local[t_i, k, 0])
                for f in range(1, 6):
                    dist = abs(local[t_i, k, f]) if f < 3 else abs(size3[p - 1, f - 3] - local[t_i, k, f - 3])
                    if dist < near_d:
                        near_d = dist
                        face = f
                normal[t_i, k, face % 3] = f32(1.0) if face >= 3 else f32(-1.0)
            elif p > n_boxes:
                r = cyl_r[p - 1 - n_boxes]
                normal[t_i, k, 0] = local[t_i, k, 0] / r
                normal[t_i, k, 1] = local[t_i, k, 1] / r
