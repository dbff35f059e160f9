"""Rendering a camera frame by ray casting every pixel through ``camera.unproject``.

Colour is anti-aliased. The default is quincunx supersampling: five taps per pixel. They are its
centre, weight 1/2, and its four corners ``(u ± 0.5, v ± 0.5)``, weight 1/8 each, shared with the
neighbours. So about two rays per pixel buy a filter as wide as 2×2 supersampling. It is symmetric
about the pixel centre, with no sub-pixel shift. ``antialias="grid"`` instead uses ``s × s``
sub-pixel samples at ``u + (i + 0.5)/s − 0.5``: s² + 1 rays per pixel.

Dense ground truth is cast through the pixel centres themselves, so it is exact at each pixel.
``distance`` is along the unit ray. ``depth`` is ``distance · ray_z``, the z-depth. Both are float32
metres. Both are 0 where nothing is hit, i.e. sky, and where the pixel is outside the lens's domain.
``depth`` is also 0 where the ray points at or past 90° from the optical axis. Any model renders, a
190° fisheye included.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import torch

from ...cameras import Camera
from .parallel import keep_heap, render_threads, torch_threads
from .raycast import cast_tiles_parts, tiles, untile
from .texture import albedo_per_ray, light
from .world import World


@dataclass
class Frame:
    """``rgb`` ``(H, W, 3)`` float32 in ``[0, 1]``; ``depth`` and ``distance`` ``(H, W)`` float32 metres."""

    rgb: np.ndarray
    depth: np.ndarray
    distance: np.ndarray


class CameraRenderer:
    """Renders one camera. Its rays are cached: an iterative ``unproject`` runs once, not per frame.

    ``T_vehicle_from_cam`` ``(4, 4)`` mounts the camera, in the OpenCV frame, on the vehicle.
    ``antialias`` is ``"quincunx"`` or ``"grid"``: ``supersample`` × ``supersample`` samples per pixel.
    ``threads`` is the cores a frame is cast on. None means ``parallel.render_threads()`` when ``render``
    is called. The frame is the same bit for bit at any count, as ``parallel`` explains.
    """

    def __init__(self, camera: Camera, T_vehicle_from_cam: np.ndarray, antialias: str = "quincunx",
                 supersample: int = 2, device: str = "cpu", threads: int | None = None) -> None:
        if antialias not in ("quincunx", "grid"):
            raise ValueError(f"antialias must be 'quincunx' or 'grid', got {antialias!r}")
        self.camera = camera
        self.T_vehicle_from_cam = np.asarray(T_vehicle_from_cam, dtype=np.float64)
        self.antialias = antialias
        self.s = int(supersample)
        self.device = device
        self.threads = threads
        W, H, s = camera.width, camera.height, self.s
        rays, valid = camera.unproject(camera.pixel_grid())
        self.rays_c = torch.as_tensor(rays, dtype=torch.float32, device=device)
        self.valid_c = torch.as_tensor(valid, device=device)
        if antialias == "quincunx":
            us, vs = np.arange(W + 1) - 0.5, np.arange(H + 1) - 0.5
        else:
            sub = (np.arange(s) + 0.5) / s - 0.5
            us = (np.arange(W)[:, None] + sub[None]).reshape(-1)
            vs = (np.arange(H)[:, None] + sub[None]).reshape(-1)
        uvs = np.stack(np.meshgrid(us, vs), -1)
        rays_s, valid_s = camera.unproject(uvs)
        self.rays_s = torch.as_tensor(rays_s, dtype=torch.float32, device=device)
        self.valid_s = torch.as_tensor(valid_s, device=device)
        # both grids cut into tiles once: centre tiles first, then the anti-aliasing samples
        self.tile = 8
        tc, ts = tiles(self.rays_c, self.tile, 0.0), tiles(self.rays_s, self.tile, 0.0)
        self.n_centre_tiles = tc.shape[0]
        self.rays_t = torch.cat([tc, ts])
        self.valid_t = torch.cat([tiles(self.valid_c, self.tile, False), tiles(self.valid_s, self.tile, False)])
        self.z_c = self.rays_c[..., 2]

    def render(self, world: World, time: float, T_world_from_vehicle: np.ndarray, threads: int | None = None
               ) -> Frame:
        """Render at ``time`` seconds, with the vehicle at ``T_world_from_vehicle`` ``(4, 4)``.

        ``threads`` is the cores for this frame. It defaults to the renderer's ``threads``, else to
        ``parallel.render_threads()``. It is 1 where frames render side by side, in ``parallel.ahead``.
        """
        threads = threads or self.threads or render_threads()
        keep_heap()
        with torch_threads(1):  # whole-frame products with one thread: their rounding is then fixed
            return self._render(world, time, T_world_from_vehicle, threads)

    def _render(self, world: World, time: float, T_world_from_vehicle: np.ndarray, threads: int) -> Frame:
        T = np.asarray(T_world_from_vehicle, dtype=np.float64) @ self.T_vehicle_from_cam
        R = torch.as_tensor(T[:3, :3], dtype=torch.float32, device=self.device)
        H, W, s, tile = self.camera.height, self.camera.width, self.s, self.tile
        rays = self.rays_t @ R.T  # (T, K, 3) world frame
        hits, alb = cast_tiles_parts(world, time, T[:3, 3], rays, self.valid_t, threads,
                                     then=lambda h: albedo_per_ray(world, h.prim, h.normal, h.local))
        nc = self.n_centre_tiles
        dist = untile(hits.distance[:nc], H, W, tile)
        dist = torch.where(torch.isfinite(dist) & self.valid_c, dist, torch.zeros(()))
        depth = (dist * self.z_c).clamp_min(0)
        quincunx = self.antialias == "quincunx"
        first = 0 if quincunx else nc
        n = (hits.prim.shape[0] - first) * hits.prim.shape[1]
        prim = hits.prim[first:].reshape(n)
        hit_albedo = alb[first:].reshape(n, 3).index_select(0, torch.nonzero(prim >= 0).squeeze(1))
        col = light(prim, hits.normal[first:].reshape(n, 3), rays[first:].reshape(n, 3), hit_albedo)
        col = (col * self.valid_t[first:].reshape(n, 1)).reshape(-1, self.valid_t.shape[1], 3)
        hs, ws = self.valid_s.shape
        sub = untile(col[nc - first:], hs, ws, tile)
        if quincunx:
            centre = untile(col[:nc], H, W, tile)
            corners = sub[:-1, :-1] + sub[1:, :-1] + sub[:-1, 1:] + sub[1:, 1:]
            rgb = 0.5 * centre + 0.125 * corners
        else:
            rgb = sub.reshape(H, s, W, s, 3).mean((1, 3))
        return Frame(rgb=rgb.cpu().numpy().astype(np.float32), depth=depth.cpu().numpy().astype(np.float32),
                     distance=dist.cpu().numpy().astype(np.float32))
