"""A simulated 64-beam spinning LiDAR, HDL-64E-like: elevations +2° to −24.8°, ~0.09° in azimuth, 120 m.

The scan is taken at one instant, without rolling-shutter motion. So points and the camera frame
rendered at the same time agree exactly. Output is KITTI's ``.bin`` layout: float32 rows x, y, z,
reflectance in the LiDAR frame. That frame has x forward, y left, z up. Reflectance is the surface
albedo's grey level.
"""

from __future__ import annotations

import numpy as np
import torch

from .parallel import keep_heap, render_threads, torch_threads
from .raycast import cast_tiles_parts, tiles, untile
from .texture import albedo_per_ray
from .world import World

ELEVATION_DEG = (2.0, -24.8)
BEAMS = 64
AZIMUTH_STEP_DEG = 0.09
MAX_RANGE = 120.0
MIN_RANGE = 0.9


def beam_rays(azimuth_step_deg: float = AZIMUTH_STEP_DEG, beams: int = BEAMS) -> np.ndarray:
    """Unit rays ``(beams, n_azimuth, 3)`` in the LiDAR frame. Azimuth runs from +180° down to −180°."""
    el = np.radians(np.linspace(ELEVATION_DEG[0], ELEVATION_DEG[1], beams))
    n_az = int(round(360.0 / azimuth_step_deg))
    az = np.radians(180.0 - (np.arange(n_az) + 0.5) * 360.0 / n_az)
    ce = np.cos(el)[:, None]
    return np.stack([ce * np.cos(az)[None], ce * np.sin(az)[None],
                     np.broadcast_to(np.sin(el)[:, None], (beams, n_az))], -1)


def scan(world: World, time: float, T_world_from_lidar: np.ndarray,
         azimuth_step_deg: float = AZIMUTH_STEP_DEG, device: str = "cpu", threads: int | None = None) -> np.ndarray:
    """One sweep at ``time``: float32 ``(N, 4)`` x, y, z, reflectance in the LiDAR frame.

    ``threads`` is the cores to cast on; None means ``parallel.render_threads()``. The sweep is the same
    bit for bit at any count.
    """
    threads = threads or render_threads()
    keep_heap()
    with torch_threads(1):
        return _scan(world, time, T_world_from_lidar, azimuth_step_deg, device, threads)


def _scan(world: World, time: float, T_world_from_lidar: np.ndarray, azimuth_step_deg: float, device: str,
          threads: int) -> np.ndarray:
    rays_l = beam_rays(azimuth_step_deg)
    R = T_world_from_lidar[:3, :3]
    rays_w = torch.as_tensor(rays_l @ R.T, dtype=torch.float32, device=device)
    valid = torch.ones(rays_w.shape[:2], dtype=torch.bool, device=device)
    tile, (h, w) = 8, valid.shape
    tiled, alb = cast_tiles_parts(world, time, T_world_from_lidar[:3, 3], tiles(rays_w, tile, 0.0),
                                  tiles(valid, tile, False), threads,
                                  then=lambda hh: albedo_per_ray(world, hh.prim, hh.normal, hh.local))
    prim, dist = untile(tiled.prim, h, w, tile), untile(tiled.distance, h, w, tile)
    keep = (prim >= 0) & (dist <= MAX_RANGE) & (dist >= MIN_RANGE)
    refl = untile(alb, h, w, tile)[keep].mean(-1)
    d = dist[keep].double().cpu().numpy()
    pts = rays_l[keep.cpu().numpy()] * d[:, None]
    return np.column_stack([pts, refl.cpu().numpy()]).astype(np.float32)
