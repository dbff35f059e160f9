"""View synthesis for any camera model: back-project with LUT rays, move, project, sample.

Target pixel (u, v) with ray r (unit, from the LUT) and predicted D:
X = r·D (D a distance along the ray) or X = r/r_z·D (D a z-depth); X' = R·X + t; p' = Π(X') through
the camera model's own torch ``project``; the source is sampled bilinearly at p' with
``grid_sample(align_corners=True)``, normalised so that u = 0 (centre of the first pixel) maps to −1
and u = W − 1 to +1 (the pixel-centre convention of docs/design.md, Conventions). Valid = projection-valid ∧ inside the
image ∧ the target's ray valid ∧ the ego mask (target pixel usable and the sample lands on usable
pixels of the source).

Mixed batches: a ``BatchGeometry`` gives every sample its own calibration (rays, ray validity and
projection, of any model). The batch is cut into runs of consecutive samples of one calibration;
each run is back-projected with its own rays, moved and projected through its own model, and the
runs are joined with one ``cat`` before sampling. A batch of one calibration is warped by its
``WarpGeometry`` exactly as before.
"""

from __future__ import annotations

from dataclasses import dataclass

import torch
import torch.nn.functional as F

from ..cameras import MODELS, Camera


@dataclass
class WarpGeometry:
    """Per-camera constants on one device: rays ``(H, W, 3)``, ray validity ``(H, W)``, the model's
    parameter tensor ``(P,)``, and the rays stored channel-first ``(3, H, W)`` (as they are, and divided
    by r_z for z-depth) so that every per-component operation of the warp runs on contiguous memory."""

    camera: Camera
    rays: torch.Tensor
    ray_valid: torch.Tensor
    params: torch.Tensor
    rays_cf: torch.Tensor
    rays_over_z_cf: torch.Tensor
    front: torch.Tensor
    all_valid: bool
    #: the parameters on the CPU, for the models' fused projection: it reads them as Python numbers
    #: (a host synchronisation per projection if they were on the GPU) and uses them as CPU scalars
    params_host: torch.Tensor | None = None

    @classmethod
    def build(cls, camera: Camera, rays, valid, device="cpu", dtype=torch.float32) -> WarpGeometry:
        """From LUT arrays ``rays (H, W, 3)`` and ``valid (H, W)`` (numpy or torch)."""
        r = torch.as_tensor(rays).to(device=device, dtype=dtype)
        v = torch.as_tensor(valid).to(device=device, dtype=torch.bool)
        if tuple(r.shape) != (camera.height, camera.width, 3):
            raise ValueError(f"rays must be ({camera.height}, {camera.width}, 3), got {tuple(r.shape)}")
        cf = r.permute(2, 0, 1).contiguous()
        rz = cf[2:3]
        front = rz > 1e-6
        over_z = (cf / torch.where(front, rz, torch.ones_like(rz))).contiguous()
        return cls(camera, r, v, camera.param_tensor(dtype, device), cf, over_z, front[0], bool(v.all()),
                   camera.param_tensor(torch.float64, "cpu"))

    @property
    def size(self) -> tuple[int, int]:
        return self.camera.width, self.camera.height

    def project(self, X: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """``(..., 3) -> (..., 2), (...)`` via ``MODELS[model].project`` (differentiable in X)."""
        return MODELS[self.camera.model].project(self.params, X)

    @property
    def ray_valid_b(self) -> torch.Tensor:
        """Ray validity as ``(1, 1, H, W)`` (broadcasts over the batch)."""
        return self.ray_valid.view(1, 1, *self.ray_valid.shape)


@dataclass
class BatchGeometry:
    """Per-sample geometry of a mixed batch: ``runs`` [(geometry, start, stop)], the batch cut into
    runs of consecutive samples of one calibration (all of one size), and the per-sample masks
    ``ray_valid`` and ``front`` ``(B, H, W)``. Built by ``BatchGeometry.select``. The warp goes run by
    run (back-projection, transform, projection) and joins the runs with one ``cat``: no per-sample
    copy of the rays, no gather, and split/cat in the backward pass."""

    runs: list[tuple[WarpGeometry, int, int]]
    ray_valid: torch.Tensor
    front: torch.Tensor
    all_valid: bool
    size: tuple[int, int]

    @classmethod
    def select(cls, geoms: list[WarpGeometry], index) -> WarpGeometry | BatchGeometry:
        """The geometry of a batch whose sample b has calibration ``geoms[index[b]]``; a
        ``WarpGeometry`` itself when every sample has the same one (the one-camera path)."""
        idx = [int(k) for k in torch.as_tensor(index).reshape(-1).tolist()]
        if len(set(idx)) == 1:
            return geoms[idx[0]]
        sizes = {geoms[k].size for k in idx}
        if len(sizes) != 1:
            raise ValueError(f"a batch's calibrations must share one size, got {sorted(sizes)}")
        runs, start = [], 0
        for b in range(1, len(idx) + 1):
            if b == len(idx) or idx[b] != idx[start]:
                runs.append((geoms[idx[start]], start, b))
                start = b
        pick = [geoms[k] for k in idx]
        return cls(runs, torch.stack([g.ray_valid for g in pick]), torch.stack([g.front for g in pick]),
                   all(g.all_valid for g in pick), sizes.pop())

    @property
    def ray_valid_b(self) -> torch.Tensor:
        """Ray validity as ``(B, 1, H, W)``."""
        return self.ray_valid.unsqueeze(1)


class _ProjectToGrid(torch.autograd.Function):
    """Points ``(B, H, W, 3)`` -> grid_sample coordinates ``(B, H, W, 2)`` and valid ``(B, H, W)``
    (projection-valid ∧ inside the image) through the model's ``project_vjp``: the grid comes out of
    the projection's own pass, and the backward pass is the model's fused vector-Jacobian product
    instead of autograd through every elementwise step of the projection."""

    @staticmethod
    def forward(ctx, pts, spec, params, size, slack):  # noqa: D102 (autograd API)
        W, H = size
        su, sv = 2.0 / max(W - 1, 1), 2.0 / max(H - 1, 1)
        grid, ok, vjp = spec.project_vjp(params, pts, (su, -1.0, sv, -1.0))
        lim = 1.0 + slack
        ok &= grid[..., 0].abs() <= lim
        ok &= grid[..., 1].abs() <= lim
        ctx.vjp = vjp
        ctx.mark_non_differentiable(ok)
        return grid, ok

    @staticmethod
    def backward(ctx, g_grid, _g_ok):  # noqa: D102
        gx, gy, gz = ctx.vjp(g_grid[..., 0], g_grid[..., 1])
        del ctx.vjp
        # channel-first memory, viewed as (B, H, W, 3) like the points it came from
        return torch.stack([gx, gy, gz], 1).permute(0, 2, 3, 1), None, None, None, None


def project_to_grid(pts: torch.Tensor, geom: WarpGeometry, slack: float
                    ) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
    """Points ``(B, H, W, 3)`` -> grid ``(B, H, W, 2)`` (align_corners=True coordinates), pixels
    ``(B, H, W, 2)`` and valid ``(B, H, W)``: projection-valid and inside [0, W−1] × [0, H−1] widened
    by ``slack`` in grid units. The model's fused backward where it has one (the pixels are then
    for inspection, without gradient); autograd through ``project`` otherwise."""
    spec = MODELS[geom.camera.model]
    W, H = geom.size
    if spec.has_project_vjp() and not geom.params.requires_grad and pts.dim() == 4:
        X = pts.float() if pts.dtype not in (torch.float32, torch.float64) else pts  # not in bf16
        p = geom.params if geom.params_host is None else geom.params_host
        grid, ok = _ProjectToGrid.apply(X, spec, p.to(X.dtype), geom.size, slack)
        uv = (grid.detach() + 1.0) * grid.new_tensor([(W - 1) / 2.0, (H - 1) / 2.0])
        return grid, uv, ok
    uv, ok = geom.project(pts)
    grid = pixels_to_grid(uv, geom.size)
    return grid, uv, ok & (grid.detach().abs().amax(-1) <= 1 + slack)


def backproject(D: torch.Tensor, rays: torch.Tensor, output: str) -> tuple[torch.Tensor, torch.Tensor]:
    """D ``(B, 1, H, W)`` metres, rays ``(H, W, 3)`` -> points ``(B, H, W, 3)`` and valid ``(1, H, W)``.

    ``output="distance"``: X = r·D. ``output="depth"``: X = r/r_z·D, valid only where r_z > 0."""
    d = D[:, 0].unsqueeze(-1)
    if output == "distance":
        return rays * d, torch.ones(rays.shape[:2], dtype=torch.bool, device=rays.device).unsqueeze(0)
    rz = rays[..., 2:3]
    ok = rz > 1e-6
    scaled = rays / torch.where(ok, rz, torch.ones_like(rz))
    return scaled * d, ok[..., 0].unsqueeze(0)


def _backproject_cf(D: torch.Tensor, geom: WarpGeometry, output: str) -> tuple[torch.Tensor, torch.Tensor | None]:
    """Channel-first back-projection: D ``(B, 1, H, W)`` -> X ``(B, 3, H, W)``, valid ``(H, W)`` or None."""
    if output == "distance":
        return geom.rays_cf.unsqueeze(0) * D, None
    return geom.rays_over_z_cf.unsqueeze(0) * D, geom.front


def _moved_points(D: torch.Tensor, T: torch.Tensor, geom: WarpGeometry, output: str):
    """D ``(b, 1, H, W)``, T ``(b, 4, 4)`` -> X' = R·X + t channel-first ``(b, 3, H, W)`` and the
    back-projection validity (``(H, W)`` or None)."""
    b, _, H, W = D.shape
    X, ok_back = _backproject_cf(D, geom, output)
    R, t = T[:, :3, :3].to(X.dtype), T[:, :3, 3:].to(X.dtype)
    return torch.baddbmm(t, R, X.reshape(b, 3, H * W)).view(b, 3, H, W), ok_back


def _move_and_project(D: torch.Tensor, T: torch.Tensor, geom, output: str, slack: float):
    """(X' ``(B, 3, H, W)``, grid, uv, valid ``(B, H, W)``) for one camera, or run by run for a
    ``BatchGeometry`` (each run its own rays and projection, joined by ``cat``)."""
    if isinstance(geom, WarpGeometry):
        Xs, ok_back = _moved_points(D, T, geom, output)
        # a (B, H, W, 3) view of channel-first memory: each component the model reads is contiguous
        grid, uv, valid = project_to_grid(Xs.permute(0, 2, 3, 1), geom, slack)
        return Xs, grid, uv, (valid if ok_back is None else valid & ok_back)
    sizes = [stop - start for _, start, stop in geom.runs]
    parts = []
    for (g, _, _), Dk, Tk in zip(geom.runs, D.split(sizes), T.split(sizes), strict=True):
        Xk, ok_back = _moved_points(Dk, Tk, g, output)
        grid, uv, valid = project_to_grid(Xk.permute(0, 2, 3, 1), g, slack)
        parts.append((Xk, grid, uv, valid if ok_back is None else valid & ok_back))
    return tuple(torch.cat(x, 0) for x in zip(*parts, strict=True))


def transform(T: torch.Tensor, X: torch.Tensor) -> torch.Tensor:
    """Rigid transform ``T (B, 4, 4)`` applied to points ``(B, H, W, 3)`` -> ``(B, H, W, 3)``."""
    R = T[:, :3, :3]
    t = T[:, :3, 3]
    return torch.einsum("bij,bhwj->bhwi", R, X) + t[:, None, None, :]


def pixels_to_grid(uv: torch.Tensor, size: tuple[int, int]) -> torch.Tensor:
    """Pixels ``(..., 2)`` -> grid_sample coordinates with align_corners=True: u=0 -> −1, u=W−1 -> +1."""
    W, H = size
    scale = uv.new_tensor([2.0 / max(W - 1, 1), 2.0 / max(H - 1, 1)])
    return uv * scale - 1.0


def warp(
    source: torch.Tensor,
    D: torch.Tensor,
    T_src_from_tgt: torch.Tensor,
    geom: WarpGeometry | BatchGeometry,
    output: str,
    mask_tgt: torch.Tensor | None = None,
    mask_src: torch.Tensor | None = None,
    source_extra: torch.Tensor | None = None,
) -> dict:
    """Reconstruct the target from ``source (B, C, H, W)`` using the target's D ``(B, 1, H, W)``.

    Returns ``"image"`` ``(B, C, H, W)``, ``"valid"`` ``(B, 1, H, W)`` bool, ``"uv"`` ``(B, H, W, 2)``,
    ``"points"`` X' in the source frame ``(B, H, W, 3)``, and ``"extra"`` (``source_extra``
    ``(B, k, H, W)`` sampled at the same places, e.g. the source's own D) when given. ``geom``: one
    camera for the whole batch, or a ``BatchGeometry`` (each sample its own rays and projection).
    """
    B, _, H, W = D.shape
    # inside the image (u in [0, W−1], v in [0, H−1], 1e-3 px slack) tested on the grid: |g| ≤ 1
    W_, H_ = geom.size
    Xs, grid, uv, valid = _move_and_project(D, T_src_from_tgt, geom, output, 2e-3 / max(min(W_, H_) - 1, 1))
    pts = Xs.permute(0, 2, 3, 1)
    if not geom.all_valid:
        valid = valid & geom.ray_valid
    # out-of-domain points carry finite placeholders (the camera contract): grid_sample with border
    # padding takes them as they are, and the mask drops them
    parts = [source] if source_extra is None else [source, source_extra]
    # source pixels are usable where their own ray is valid and the ego mask allows
    if mask_src is not None or not geom.all_valid:
        usable = geom.ray_valid_b.to(source.dtype).expand(B, 1, H, W)
        if mask_src is not None:
            usable = usable * mask_src.to(source.dtype)
        parts.append(usable)
    stack = parts[0] if len(parts) == 1 else torch.cat(parts, 1)
    sampled = F.grid_sample(stack, grid.to(stack.dtype), mode="bilinear", padding_mode="border", align_corners=True)
    C = source.shape[1]
    out = {"image": sampled[:, :C], "uv": uv, "points": pts}
    k = C
    if source_extra is not None:
        out["extra"] = sampled[:, k : k + source_extra.shape[1]]
        k += source_extra.shape[1]
    valid = valid.unsqueeze(1)
    if len(parts) > (1 if source_extra is None else 2):
        valid = valid & (sampled[:, k : k + 1] > 0.999)
    if mask_tgt is not None:
        valid = valid & (mask_tgt > 0.5)
    out["valid"] = valid
    return out
