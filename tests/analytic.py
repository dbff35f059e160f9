"""Analytic textured scenes rendered exactly through any Camera: ground truth for view synthesis.

The scene is an axis-aligned box room (half extents ``room``) with optional spheres inside, and a
smooth 3-D texture (sums of sinusoids of the world point), so an image, its distance map and any
other pose's image are known in closed form. Used by the tests (warping with the true depth and
pose must reconstruct the target) and as a tiny in-memory dataset with the ``MonoDataset`` item
layout (for resume and DDP tests). Poses are camera-to-world: X_w = R·X_c + c (OpenCV axes).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import torch

from urdn_cli.cameras import Camera


@dataclass(frozen=True)
class Scene:
    """Box room ``[-rx, rx]×[-ry, ry]×[-rz, rz]`` and spheres ``(cx, cy, cz, radius)``."""

    room: tuple[float, float, float] = (6.0, 2.0, 30.0)
    spheres: tuple[tuple[float, float, float, float], ...] = ()
    freq: float = 1.0
    seed: int = 0
    _phase: np.ndarray = field(default=None, repr=False, compare=False)

    def __post_init__(self) -> None:
        rng = np.random.default_rng(self.seed)
        object.__setattr__(self, "_phase", rng.uniform(0, 2 * np.pi, (3, 4)))

    def texture(self, X: np.ndarray) -> np.ndarray:
        """World points ``(..., 3)`` -> RGB ``(..., 3)`` in [0.05, 0.95]; smooth (period ≥ 2π/freq/1.7 m)."""
        f = self.freq
        x, y, z = X[..., 0], X[..., 1], X[..., 2]
        ph = self._phase
        out = []
        for c in range(3):
            v = (
                0.5
                + 0.18 * np.sin(f * (1.3 * x + 0.7 * z) + ph[c, 0])
                + 0.14 * np.sin(f * (0.9 * y - 1.1 * z) + ph[c, 1])
                + 0.1 * np.sin(f * (1.7 * x + 0.8 * y) + ph[c, 2])
                + 0.03 * np.sin(f * 0.5 * (x + y + z) + ph[c, 3])
            )
            out.append(v)
        return np.clip(np.stack(out, -1), 0.05, 0.95)

    def intersect(self, origin: np.ndarray, dirs: np.ndarray) -> np.ndarray:
        """Distance along unit ``dirs (..., 3)`` from ``origin (3,)`` to the first surface ``(...)``."""
        half = np.asarray(self.room, dtype=np.float64)
        with np.errstate(divide="ignore", invalid="ignore"):
            bound = np.where(dirs > 0, half, -half)
            t_axes = np.where(np.abs(dirs) > 1e-12, (bound - origin) / dirs, np.inf)
        t = t_axes.min(-1)
        for sx, sy, sz, rad in self.spheres:
            oc = origin - np.array([sx, sy, sz])
            b = (dirs * oc).sum(-1)
            c = float(oc @ oc) - rad * rad
            disc = b * b - c
            hit = disc > 0
            root = -b - np.sqrt(np.where(hit, disc, 0.0))
            t = np.where(hit & (root > 1e-6) & (root < t), root, t)
        return t


def yaw_pose(c: tuple[float, float, float], yaw: float = 0.0) -> np.ndarray:
    """Camera-to-world ``(4, 4)``: rotation ``yaw`` (radians) about the camera's y (down) axis, centre ``c``."""
    cy, sy = np.cos(yaw), np.sin(yaw)
    T = np.eye(4)
    T[:3, :3] = [[cy, 0, sy], [0, 1, 0], [-sy, 0, cy]]
    T[:3, 3] = c
    return T


def render(scene: Scene, camera: Camera, T_world_from_cam: np.ndarray, rays=None, valid=None):
    """Image ``(3, H, W)`` float32 in [0, 1], distance ``(H, W)`` float64 and ray validity ``(H, W)``.

    ``rays``/``valid`` (e.g. a LUT's) default to ``camera.unproject`` of the pixel grid; invalid
    pixels are black with distance 0."""
    if rays is None:
        rays, valid = camera.unproject(camera.pixel_grid())
    rays = np.asarray(rays, dtype=np.float64)
    valid = np.asarray(valid, dtype=bool)
    R, c = T_world_from_cam[:3, :3], T_world_from_cam[:3, 3]
    dirs = rays @ R.T
    t = scene.intersect(c, dirs)
    Xw = c + dirs * t[..., None]
    img = scene.texture(Xw)
    img = np.where(valid[..., None], img, 0.0)
    dist = np.where(valid, t, 0.0)
    return img.transpose(2, 0, 1).astype(np.float32), dist, valid


def relative_pose(T_w_tgt: np.ndarray, T_w_src: np.ndarray) -> np.ndarray:
    """T_src_from_tgt ``(4, 4)`` mapping target-camera points into the source camera."""
    return np.linalg.inv(T_w_src) @ T_w_tgt


class SceneDataset(torch.utils.data.Dataset):
    """Frames of a camera driving forward through analytic scenes, with the ``MonoDataset`` item layout:
    ``color``/``color_aug`` ``(3, 3, H, W)``, ``displacement`` ``(2,)``, ``mask`` ``(1, H, W)``,
    ``index``, ``line``; plus ``distance`` and ``depth`` ``(1, H, W)`` of the middle frame (ground truth).
    """

    def __init__(self, camera: Camera, n: int = 8, speed: float = 0.6, seed: int = 0, odometry: bool = True):
        self.camera = camera
        self.has_odometry = odometry
        self.n = n
        self.rays, self.valid = camera.unproject(camera.pixel_grid())
        rng = np.random.default_rng(seed)
        self.items = []
        for i in range(n):
            scene = Scene(
                room=(float(rng.uniform(4, 7)), 2.0, 40.0),
                spheres=((float(rng.uniform(-2, 2)), 0.5, float(rng.uniform(5, 12)), 1.2),),
                seed=int(rng.integers(1 << 30)),
            )
            x0, z0 = float(rng.uniform(-1, 1)), float(rng.uniform(-20, -10))
            yaw = float(rng.uniform(-0.05, 0.05))
            step = speed * float(rng.uniform(0.8, 1.2))
            self.items.append((scene, x0, z0, yaw, step, f"scene_{i:03d} {i:010d} l"))

    def __len__(self) -> int:
        return self.n

    def __getitem__(self, i: int) -> dict:
        scene, x0, z0, yaw, step, line = self.items[i]
        frames, dist = [], None
        d = np.array([np.sin(yaw), 0.0, np.cos(yaw)])
        for k in (-1, 0, 1):
            c = np.array([x0, 0.0, z0]) + k * step * d
            img, dk, _ = render(scene, self.camera, yaw_pose(tuple(c), yaw), self.rays, self.valid)
            frames.append(img)
            if k == 0:
                dist = dk
        color = torch.from_numpy(np.stack(frames))
        disp = [step, step] if self.has_odometry else [float("nan")] * 2
        depth = dist * self.rays[..., 2]
        H, W = dist.shape
        return {
            "color": color,
            "color_aug": color.clone(),
            "displacement": torch.tensor(disp, dtype=torch.float32),
            "mask": torch.ones(1, H, W),
            "index": i,
            "line": line,
            "distance": torch.from_numpy(dist.astype(np.float32))[None],
            "depth": torch.from_numpy(np.where(depth > 0, depth, 0).astype(np.float32))[None],
        }
