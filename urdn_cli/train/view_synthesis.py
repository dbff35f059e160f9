"""View synthesis for any camera model: back-project with LUT rays, move, project, sample.

Target pixel (u, v) with ray r (unit, from the LUT) and predicted D:
X = r·D (D a distance along the ray) or X = r/r_z·D (D a z-depth); X' = R·X + t; p' = Π(X') through
the camera model's own torch ``project``; the source is sampled bilinearly at p' with
``grid_sample(align_corners=True)``, normalised so that u = 0 (centre of the first pixel) maps to −1
and u = W − 1 to +1 (the pixel-centre convention of docs/design.md, Conventions). Valid = projection-valid ∧ inside the
image ∧ the target's ray valid ∧ the ego mask (target pixel usable and the sample lands on usable
pixels of the source).

Mixed batches: a ``BatchGeometry`` gives every sample its own calibration (rays, ray validity and
projection, of any model). Its per-sample tables (the rays ``(B, 3, H, W)`` each sample back-projects
with, the ray validity ``(B, H, W)``) are stacked once, when the batch's geometry is first used, and
serve every warp of the step (each source frame, sequence and scale); the whole batch is
back-projected and moved in one pass, and only the projection goes run by run (consecutive samples
of one calibration, each through its own model) on views of the moved points, the runs' grids
joined with one ``cat`` before sampling. Per sample the numbers are those of the one-camera path. A
batch of one calibration is warped by its ``WarpGeometry`` exactly as before.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import torch
import torch.nn.functional as F

from ..cameras import MODELS, Camera


@dataclass
class WarpGeometry:
    """Per-camera constants on one device: rays ``(H, W, 3)``, ray validity ``(H, W)``, the model's
    parameter tensor ``(P,)``, and the rays stored channel-first ``(3, H, W)`` (as they are, and divided
    by r_z for z-depth) so that every per-component operation of the warp runs on contiguous memory;
    ``rays`` is a view of ``rays_cf``."""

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
        # ``rays`` is a (H, W, 3) view of the channel-first copy: one copy of the rays is held, not two
        return cls(camera, cf.permute(1, 2, 0), v, camera.param_tensor(dtype, device), cf, over_z, front[0],
                   bool(v.all()), camera.param_tensor(torch.float64, "cpu"))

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
    runs of consecutive samples of one calibration (all of one size), and the per-sample ray validity
    ``ray_valid`` ``(B, H, W)``. Built by ``BatchGeometry.select``. ``stacked(name)`` is a per-sample
    table ``(B, ...)`` of the runs' ``WarpGeometry`` tensor ``name`` (``rays_cf``, ``rays_over_z_cf``,
    ``front``), made on first use and kept: every warp of the step shares it."""

    runs: list[tuple[WarpGeometry, int, int]]
    ray_valid: torch.Tensor
    all_valid: bool
    size: tuple[int, int]
    _stacked: dict = field(default_factory=dict, repr=False)

    def stacked(self, name: str) -> torch.Tensor:
        """The runs' tensor ``name`` ``(...)`` of each sample, stacked to ``(B, ...)`` (once)."""
        t = self._stacked.get(name)
        if t is None:
            t = torch.cat([getattr(g, name).unsqueeze(0).expand(stop - start, *getattr(g, name).shape)
                           for g, start, stop in self.runs])
            self._stacked[name] = t
        return t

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
        return cls(runs, torch.stack([g.ray_valid for g in pick]), all(g.all_valid for g in pick), sizes.pop())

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
    grid, uv, ok = _project(pts, geom, slack)
    return grid, (_grid_to_pixels(grid, geom.size) if uv is None else uv), ok


def _project(pts: torch.Tensor, geom: WarpGeometry, slack: float):
    """``project_to_grid`` with the pixels None where they are the grid's (``_grid_to_pixels``): the
    fused path, whose pixels a mixed batch computes once for all its runs."""
    spec = MODELS[geom.camera.model]
    if spec.has_project_vjp() and not geom.params.requires_grad and pts.dim() == 4:
        X = pts.float() if pts.dtype not in (torch.float32, torch.float64) else pts  # not in bf16
        p = geom.params if geom.params_host is None else geom.params_host
        grid, ok = _ProjectToGrid.apply(X, spec, p.to(X.dtype), geom.size, slack)
        return grid, None, ok
    uv, ok = geom.project(pts)
    grid = pixels_to_grid(uv, geom.size)
    return grid, uv, ok & (grid.detach().abs().amax(-1) <= 1 + slack)


def _grid_to_pixels(grid: torch.Tensor, size: tuple[int, int]) -> torch.Tensor:
    """align_corners=True grid ``(..., 2)`` -> pixels ``(..., 2)``, without gradient."""
    W, H = size
    return (grid.detach() + 1.0) * grid.new_tensor([(W - 1) / 2.0, (H - 1) / 2.0])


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


def _move(D: torch.Tensor, T: torch.Tensor, rays_cf: torch.Tensor) -> torch.Tensor:
    """X' = R·(rays·D) + t channel-first ``(b, 3, H, W)``: D ``(b, 1, H, W)``, T ``(b, 4, 4)``, rays
    ``(3, H, W)`` or per sample ``(b, 3, H, W)``."""
    b, _, H, W = D.shape
    X = (rays_cf.unsqueeze(0) if rays_cf.dim() == 3 else rays_cf) * D
    R, t = T[:, :3, :3].to(X.dtype), T[:, :3, 3:].to(X.dtype)
    return torch.baddbmm(t, R, X.reshape(b, 3, H * W)).view(b, 3, H, W)


def _move_and_project(D: torch.Tensor, T: torch.Tensor, geom, output: str, slack: float):
    """(X' ``(B, 3, H, W)``, grid, uv, valid ``(B, H, W)``) for one camera, or for a ``BatchGeometry``:
    the whole batch moved at once with its stacked per-sample rays, then projected run by run (each
    run through its own model, on a view of X'), the runs' grids joined by ``cat``."""
    if isinstance(geom, WarpGeometry):
        Xs, ok_back = _moved_points(D, T, geom, output)
        # a (B, H, W, 3) view of channel-first memory: each component the model reads is contiguous
        grid, uv, valid = project_to_grid(Xs.permute(0, 2, 3, 1), geom, slack)
        return Xs, grid, uv, (valid if ok_back is None else valid & ok_back)
    Xs = _move(D, T, geom.stacked("rays_cf" if output == "distance" else "rays_over_z_cf"))
    # split, not slices: the backward pass joins the runs' gradients with one cat (a slice's would
    # add each into a zero tensor of the whole batch)
    pieces = Xs.split([stop - start for _, start, stop in geom.runs])
    parts = [_project(Xk.permute(0, 2, 3, 1), g, slack) for (g, _, _), Xk in zip(geom.runs, pieces, strict=True)]
    grid, valid = torch.cat([p[0] for p in parts]), torch.cat([p[2] for p in parts])
    if all(p[1] is None for p in parts):  # every run fused: the pixels of the joined grid, at once
        uv = _grid_to_pixels(grid, geom.size)
    else:
        uv = torch.cat([_grid_to_pixels(g_, geom.size) if u is None else u for g_, u, _ in parts])
    return Xs, grid, uv, (valid if output == "distance" else valid & geom.stacked("front"))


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
