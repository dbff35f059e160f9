"""The self-supervised objective: depth and pose forward passes, view synthesis, the loss terms.

Frames t−1, t, t+1 (index 0, 1, 2 of ``color``). Forward sequence: t−1 and t+1 reconstruct t
(per-pixel minimum over the two). Backward sequence: t reconstructs t−1 and t+1 (each on its own).
Poses: the pose network sees (t−1, t) and (t, t+1) and gives T_{later←earlier}; scale-aware runs
replace each translation by t/‖t‖·Δx from the odometry displacement. A source with Δx ≈ 0 (no
motion) has nothing to teach and is excluded; a step where nothing is valid is reported as empty.
L = Σ_n L_n / 2^(n−1) over the scales n = 1..4, with
L_n = photometric (forward [+ backward]) + β·smoothness + γ·cross-sequence consistency.

The paper's stages, one function each (``compute_tensors`` strings them together):

- ``run_networks``: depth of t (or of t−1, t, t+1) and the poses of both pairs (``Poses``);
- ``scale_inputs``: what scale n is scored on (``ScaleInputs``): the super-resolution output
  upsampled to the input size, or each scale at its own size (``loss.resolution = native``);
- ``forward_sequence``: t−1 and t+1 reconstruct t (with ``automask`` and percentile clipping);
- ``backward_sequence``: t reconstructs t−1 and t+1;
- ``cross_sequence_consistency``: each warp's D against the D the source frame's own depth map gives;
- ``smoothness_term``: edge-aware smoothness of the inverse depth.
"""

from __future__ import annotations

import contextlib
from dataclasses import dataclass, field, fields

import torch
import torch.nn.functional as F

from ..nets.output import sigmoid_to_metres
from ..nets.pose import invert_pose, pose_matrix
from . import losses as L
from .config import AblationConfig, LossConfig
from .terms import TERMS
from .view_synthesis import BatchGeometry, WarpGeometry, warp

#: displacements below this (metres) count as "not moving"
MIN_DISPLACEMENT = 1e-3


@dataclass
class ObjectiveSettings:
    """The loss knobs: the config's ``[loss]`` and ``[ablation]`` sections, wrapped (not copied), and what
    the run resolved for its camera: the output (depth or distance), scale-awareness and the scored
    resolution (``full``, or ``native``: each scale's loss at its own size, needing per-scale geometry)."""

    loss: LossConfig = field(default_factory=LossConfig)
    ablation: AblationConfig = field(default_factory=AblationConfig)
    output: str = "depth"
    scale_aware: bool = True
    resolution: str = "full"

    @classmethod
    def from_config(cls, cfg, output: str, scale_aware: bool, resolution: str | None = None) -> ObjectiveSettings:
        """``resolution``: loss.resolution resolved for the camera ("auto" alone counts as "full")."""
        return cls(loss=cfg.loss, ablation=cfg.ablation, output=output, scale_aware=scale_aware,
                   resolution=resolution or ("full" if cfg.loss.resolution == "auto" else cfg.loss.resolution))

    @classmethod
    def of(cls, **knobs) -> ObjectiveSettings:
        """Settings from flat knobs (``of(automask=False, num_scales=2, output="distance")``): a ``[loss]``
        or ``[ablation]`` key goes to its section; ``output``, ``scale_aware`` and the resolved
        ``resolution`` stay on the settings."""
        own = {k: knobs.pop(k) for k in ("output", "scale_aware", "resolution") if k in knobs}
        in_loss = {f.name for f in fields(LossConfig)}
        loss = {k: knobs.pop(k) for k in list(knobs) if k in in_loss}
        return cls(loss=LossConfig(**loss), ablation=AblationConfig(**knobs), **own)


def scale_translation(T: torch.Tensor, displacement: torch.Tensor) -> torch.Tensor:
    """T ``(B, 4, 4)`` with translation replaced by t/‖t‖·Δx, Δx ``(B,)`` metres. NaN Δx (no odometry)
    leaves T unchanged; ‖t‖ = 0 gives a zero translation (finite, no NaN gradient)."""
    t = T[:, :3, 3]
    n = torch.sqrt((t * t).sum(-1, keepdim=True) + 1e-12)
    dx = displacement.to(T.dtype).unsqueeze(-1)
    known = torch.isfinite(dx)
    t_new = torch.where(known, t / n * torch.where(known, dx, torch.zeros_like(dx)), t)
    out = T.clone()
    out[:, :3, 3] = t_new
    return out


def _pose_forward(pose_net, frames: torch.Tensor, camera=None):
    """Both pairs (t−1, t) and (t, t+1) through the network in one batch (DDP-friendly); ``camera``: the
    samples' camera maps (``train/camera_input.py``), tiled over the two pairs by the network."""
    pairs = torch.cat([torch.cat([frames[:, 0], frames[:, 1]], 1), torch.cat([frames[:, 1], frames[:, 2]], 1)], 0)
    return pose_net(pairs) if camera is None else pose_net(pairs, camera)


def _poses_from(pose_out, B: int, displacement: torch.Tensor, scale_aware: bool):
    aa, tr = pose_out
    T = pose_matrix(aa.float(), tr.float())
    if scale_aware:
        T = scale_translation(T, torch.cat([displacement[:, 0], displacement[:, 1]], 0))
    return T[:B], T[B:], (aa, tr)


def _photometric_term(recons, valids, target, identities, id_valids, s: ObjectiveSettings):
    """Min over sources, auto-mask, percentile clipping, masked mean -> (loss, count, mask, per-pixel).

    ``recons``/``identities``: the warped and the unwarped sources ``(B, 3, h, w)``; ``valids``/
    ``id_valids`` their masks ``(B, 1, h, w)`` bool; ``target`` ``(B, 3, h, w)``. Returns the masked
    mean (0-dim), the pixels it is over (0-dim long), the mask and the per-pixel loss ``(B, 1, h, w)``.
    """
    w = s.loss.ssim_weight
    per = [L.photometric(r, target, w) for r in recons]
    loss, valid = L.min_over_sources(per, valids)
    mask = valid
    if s.ablation.automask:
        mask = mask & automask(loss, identities, id_valids, target, s)
    if s.ablation.clipping:
        loss = L.percentile_clip(loss, mask, s.loss.percentile)
    value, n = L.masked_mean(loss, mask)
    return value, n, mask, loss


def automask(loss: torch.Tensor, identities, id_valids, target: torch.Tensor, s: ObjectiveSettings) -> torch.Tensor:
    """Monodepth2's auto-mask ``(B, 1, h, w)`` bool: pixels whose reconstruction ``loss`` ``(B, 1, h, w)``
    beats the best unwarped source (``identities`` ``(B, 3, h, w)`` each, valid where ``id_valids``)."""
    ident = [L.photometric(i, target, s.loss.ssim_weight) for i in identities]
    ident_min, ident_valid = L.min_over_sources(ident, id_valids)
    ident_min = torch.where(ident_valid, ident_min, torch.full_like(ident_min, L.BIG))
    return L.automask(loss, ident_min)


@dataclass
class Poses:
    """The pose network's answer for a batch of B: ``T_a`` = T_{t←t−1} and ``T_b`` = T_{t+1←t}
    ``(B, 4, 4)`` (translations rescaled by odometry when scale-aware), ``moving_a``/``moving_b``
    ``(B, 1, 1, 1)`` bool (the pair moved: it has something to teach), ``moving`` ``(B, 2)`` and the raw
    outputs ``raw`` (axis-angle, translation; kept so an empty step touches them)."""

    T_a: torch.Tensor
    T_b: torch.Tensor
    moving: torch.Tensor
    moving_a: torch.Tensor
    moving_b: torch.Tensor
    raw: tuple


@dataclass
class ScaleInputs:
    """What scale n is scored on, at the scored size (h, w): the input size, or scale n's own size
    when ``loss.resolution`` is native.

    ``geom``: the warp geometry of that size; ``frames``: t−1, t, t+1, each ``(B, 3, h, w)``; ``ego``
    ``(B, 1, h, w)`` (the ego mask) and ``ego_w`` (the same, or None when every pixel is usable: then
    none is sampled); ``ident_valid`` ``(B, 1, h, w)`` bool (a ray and not the ego mask); ``D(k)``: D
    of frame k ``(B, 1, h, w)`` metres; ``native``: D of every frame the network ran on, at its own
    scale-n size ``(kB, 1, H/2^n, W/2^n)`` (k = 3, or 1 when only t ran); ``stacked``: k = 3."""

    geom: WarpGeometry | BatchGeometry
    frames: list[torch.Tensor]
    ego: torch.Tensor
    ego_w: torch.Tensor | None
    ident_valid: torch.Tensor
    metres: torch.Tensor
    native: torch.Tensor
    stacked: bool
    B: int

    def D(self, k: int) -> torch.Tensor:
        """D of frame k (0, 1, 2: t−1, t, t+1) ``(B, 1, h, w)`` metres from the stacked output."""
        return self.metres[k * self.B : (k + 1) * self.B] if self.stacked else self.metres


def run_networks(batch: dict, depth_net, pose_net, s: ObjectiveSettings, autocast=None) -> tuple[dict, Poses]:
    """The depth network on the frames the objective needs (t alone, or t−1, t, t+1 stacked frame-major
    ``(3B, 3, H, W)`` when the backward sequence or cross-sequence consistency is on) and the pose
    network on both pairs. Returns the depth network's outputs and the ``Poses``."""
    color_aug = batch["color_aug"]
    B, _, _, H, W = color_aug.shape
    disp = batch["displacement"].to(color_aug.device)
    stacked = s.ablation.backward_sequence or s.ablation.cross_sequence
    inputs = color_aug.transpose(0, 1).reshape(3 * B, 3, H, W) if stacked else color_aug[:, 1]
    ctx = autocast or contextlib.nullcontext
    cam = batch.get("camera_maps")  # each sample's camera maps (model.camera_input = rays, several calibrations)
    with ctx():
        out = depth_net(inputs) if cam is None else depth_net(inputs, cam)
        pairs_out = _pose_forward(pose_net, color_aug, cam)
    T_a, T_b, raw = _poses_from(pairs_out, B, disp, s.scale_aware)  # T_{t←t−1}, T_{t+1←t}
    moving = torch.isnan(disp) | (disp > MIN_DISPLACEMENT) if s.scale_aware else torch.ones_like(disp, dtype=torch.bool)
    if "pair" in batch:  # no frame t+1: nothing to learn from the t ↔ t+1 pair
        moving = moving & torch.stack([torch.ones_like(batch["pair"], dtype=torch.bool),
                                       ~batch["pair"].to(moving.device).bool()], 1)
    return out, Poses(T_a, T_b, moving, moving[:, 0].view(B, 1, 1, 1), moving[:, 1].view(B, 1, 1, 1), raw)


def scale_inputs(n: int, out: dict, batch: dict, geom, geoms, s: ObjectiveSettings, mask_full: bool,
                 depth_range: tuple[float, float]) -> ScaleInputs:
    """Scale n's frames, ego mask, geometry and D. Full resolution (the paper's super-resolution
    multi-scale): the depth network's scale-n output upsampled to the input size ``("metres", n)``,
    scored against the full-size frames. Native (``s.resolution``): scale n's own output, scored at its
    size on area-downsampled frames and ego mask with ``geoms[n]``."""
    color, ego = batch["color"], batch["mask"].to(batch["color"].device)
    B = color.shape[0]
    frames = [color[:, 0], color[:, 1], color[:, 2]]
    g, ego_n = geom, ego
    native = sigmoid_to_metres(out[("sigmoid", n)].float(), s.output, *depth_range)
    D = out[("metres", n)].float()
    if s.resolution == "native" and n > 0:
        g = geoms[n]
        hw = (g.size[1], g.size[0])
        D = native
        frames = [F.interpolate(f_, size=hw, mode="area") for f_ in frames]
        ego_n = (F.interpolate(ego, size=hw, mode="area") > 0.999).to(ego.dtype)
    return ScaleInputs(geom=g, frames=frames, ego=ego_n, ego_w=None if mask_full else ego_n,
                       ident_valid=g.ray_valid_b & (ego_n > 0.5), metres=D, native=native,
                       stacked=s.ablation.backward_sequence or s.ablation.cross_sequence, B=B)


def forward_sequence(x: ScaleInputs, p: Poses, s: ObjectiveSettings):
    """Sources t−1 (T_{t−1←t} = T_a⁻¹) and t+1 (T_{t+1←t} = T_b) reconstruct t with D_t; per pixel the
    better of the two (``_photometric_term``). With cross-sequence consistency each warp also samples
    the source frame's own D. Returns (loss 0-dim, pixels 0-dim long, mask ``(B, 1, h, w)``, warps:
    [(warp dict, valid ``(B, 1, h, w)``)] for t−1 and t+1)."""
    D_t = x.D(1)
    g, f, ego_w = x.geom, x.frames, x.ego_w
    wp = warp(f[0], D_t, invert_pose(p.T_a), g, s.output, ego_w, ego_w, x.D(0) if s.ablation.cross_sequence else None)
    wn = warp(f[2], D_t, p.T_b, g, s.output, ego_w, ego_w, x.D(2) if s.ablation.cross_sequence else None)
    vp, vn = wp["valid"] & p.moving_a, wn["valid"] & p.moving_b
    idv = x.ident_valid
    loss, count, mask, _ = _photometric_term([wp["image"], wn["image"]], [vp, vn], f[1], [f[0], f[2]],
                                             [idv & p.moving_a, idv & p.moving_b], s)
    return loss, count, mask, [(wp, vp), (wn, vn)]


def backward_sequence(x: ScaleInputs, p: Poses, s: ObjectiveSettings, like: torch.Tensor):
    """t reconstructs t−1 (with D_{t−1}, T_{t←t−1} = T_a) and t+1 (with D_{t+1}, T_{t←t+1} = T_b⁻¹), each
    on its own; the loss is their mean. With cross-sequence consistency each warp also samples D_t.
    Returns (loss 0-dim, pixels 0-dim long, warps [(warp dict, valid ``(B, 1, h, w)``)])."""
    f, g, ego_w = x.frames, x.geom, x.ego_w
    loss, count, warps = like.new_zeros(()), like.new_zeros((), dtype=torch.long), []
    for D_k, T_k, tgt_k, mv in ((x.D(0), p.T_a, f[0], p.moving_a), (x.D(2), invert_pose(p.T_b), f[2], p.moving_b)):
        wk = warp(f[1], D_k, T_k, g, s.output, ego_w, ego_w, x.D(1) if s.ablation.cross_sequence else None)
        vk = wk["valid"] & mv
        pb, cb, _, _ = _photometric_term([wk["image"]], [vk], tgt_k, [f[1]], [x.ident_valid & mv], s)
        loss = loss + pb / 2
        count = count + cb
        warps.append((wk, vk))
    return loss, count, warps


def cross_sequence_consistency(warps, output: str) -> list[tuple[torch.Tensor, torch.Tensor]]:
    """Per warp (``"points"`` the target's points in the source camera ``(B, h, w, 3)``, ``"extra"`` the
    source frame's own D sampled there ``(B, 1, h, w)``) the masked mean of their disagreement
    (``losses.consistency``): (value 0-dim, pixels 0-dim)."""
    return [L.consistency(_seen_D(w["points"], output), w["extra"], v) for w, v in warps]


def smoothness_term(x: ScaleInputs, s: ObjectiveSettings) -> torch.Tensor:
    """Edge-aware smoothness (``losses.smoothness``, 0-dim) of the inverse depth at the network's own
    scale-n size, of every frame used as a target (t alone without the backward sequence), against its
    image area-downsampled to that size."""
    imgs = torch.cat(x.frames, 0) if x.stacked else x.frames[1]
    if imgs.shape[-2:] != x.native.shape[-2:]:
        imgs = F.interpolate(imgs, size=x.native.shape[-2:], mode="area")
    if s.ablation.backward_sequence or not x.stacked:
        return L.smoothness(1.0 / x.native, imgs)
    B = x.B
    return L.smoothness(1.0 / x.native[B : 2 * B], imgs[B : 2 * B])


def compute_tensors(batch: dict, depth_net, pose_net, geom: WarpGeometry | BatchGeometry, s: ObjectiveSettings,
                    autocast=None, geoms: list[WarpGeometry | BatchGeometry] | None = None) -> dict:
    """Run the networks on ``batch`` and return the loss terms, with no host synchronisation when
    ``batch["mask_full"]`` is given (the training loader's collate sets it): every number stays a
    device tensor, ``"terms"`` {name: 0-dim tensor}, ``"valid_pixels"`` 0-dim long, ``"empty"``
    0-dim bool (``compute`` reads them back as Python numbers).

    The stages, per scale n (``scale_inputs``): ``forward_sequence``, ``backward_sequence``,
    ``cross_sequence_consistency``, ``smoothness_term``; L_n = photo + photo_bwd + β·smooth +
    γ·consist, L = Σ_n L_n / 2^n.

    batch: ``color`` / ``color_aug`` ``(B, 3, 3, H, W)``, ``displacement`` ``(B, 2)``, ``mask``
    ``(B, 1, H, W)``. Returns ``"loss"`` (scalar), ``"terms"``, ``"valid_pixels"``,
    ``"empty"`` (see above), ``"moving"`` ``(B, 2)`` bool, and tensors for sample images (``"depth"``,
    ``"recon"``, ``"mask"``) at scale 0. ``autocast``: a context-manager factory wrapped around the
    two networks only (bf16 on CUDA); geometry and losses always run in float32. ``geoms``: the
    geometry of every scale (``geoms[n]`` at (W/2^n, H/2^n)), needed when ``s.resolution`` is
    ``"native"``: scale n is then scored at its own size, on area-downsampled frames and ego mask.
    A ``BatchGeometry`` (``BatchGeometry.select``) warps each sample with its own calibration.
    ``batch["pair"]`` ``(B,)`` bool, when present, marks samples with no frame t+1 (WoodScape's
    (previous, current) pairs; frame 2 is then a copy of frame t): their t+1 source is left out of
    every term, so they train on t−1 ↔ t alone.
    """
    if s.resolution == "native" and (geoms is None or len(geoms) < s.loss.num_scales):
        raise ValueError("loss.resolution = native needs the geometry of every scale")
    color = batch["color"]
    out, poses = run_networks(batch, depth_net, pose_net, s, autocast)
    # every ego-mask pixel usable (then no ego mask is sampled): decided on the CPU by the loader's
    # collate when it says so (``mask_full``), else read here (a host synchronisation). Area
    # downsampling keeps a full mask full and a holed one holed, so one answer serves every scale.
    mask_full = batch.get("mask_full")
    if mask_full is None:
        mask_full = bool((batch["mask"].to(color.device) > 0.5).all())
    depth_range = depth_net_range(depth_net)
    total = color.new_zeros(())
    terms: dict[str, torch.Tensor] = {}
    valid_pixels = color.new_zeros((), dtype=torch.long)
    vis: dict = {}
    for n in range(s.loss.num_scales):
        x = scale_inputs(n, out, batch, geom, geoms, s, mask_full, depth_range)
        photo_f, cnt, mask_f, fwd = forward_sequence(x, poses, s)
        Ln = photo_f
        valid_pixels += cnt
        consist_vals = cross_sequence_consistency(fwd, s.output) if s.ablation.cross_sequence else []
        photo_b = color.new_zeros(())
        if s.ablation.backward_sequence:
            photo_b, cb, bwd = backward_sequence(x, poses, s, color)
            valid_pixels += cb
            if s.ablation.cross_sequence:
                consist_vals += cross_sequence_consistency(bwd, s.output)
            Ln = Ln + photo_b
        smooth = smoothness_term(x, s)
        Ln = Ln + s.loss.smoothness * smooth
        consist = _mean_of_nonempty(consist_vals, color)
        Ln = Ln + s.loss.consistency * consist
        total = total + Ln / (2**n)
        for name, v in zip(TERMS[1:], (photo_f, photo_b, smooth, consist), strict=True):  # TERMS[0]: the total
            terms[name] = terms.get(name, 0.0) + v.detach() / (2**n)
        if n == 0:
            vis = {"depth": x.D(1).detach(), "recon": fwd[0][0]["image"].detach(), "mask": mask_f.detach()}
    empty = (valid_pixels == 0) | ~torch.isfinite(total)
    # an empty step's loss is a finite, differentiable zero so every caller can treat the step
    # uniformly (touching every output of both networks, so DistributedDataParallel sees all
    # gradients); chosen on the device, without reading ``empty`` on the host
    touched = [*_outputs(out), *poses.raw]
    zero = sum((p.float().sum() * 0.0 for p in touched), color.new_zeros(()))
    total = torch.where(empty, zero, total)
    terms["loss"] = total.detach()
    return {"loss": total, "terms": terms, "valid_pixels": valid_pixels, "empty": empty, "moving": poses.moving,
            **vis}


def compute(batch: dict, depth_net, pose_net, geom: WarpGeometry | BatchGeometry, s: ObjectiveSettings,
            autocast=None, geoms: list[WarpGeometry | BatchGeometry] | None = None) -> dict:
    """``compute_tensors`` with the bookkeeping read back to the host: ``"terms"`` {name: float},
    ``"valid_pixels"`` int, ``"empty"`` bool (for callers outside the training step)."""
    res = compute_tensors(batch, depth_net, pose_net, geom, s, autocast, geoms)
    return {**res, "terms": {k: float(v) for k, v in res["terms"].items()},
            "valid_pixels": int(res["valid_pixels"]), "empty": bool(res["empty"])}


def _mean_of_nonempty(vals: list[tuple[torch.Tensor, torch.Tensor]], like: torch.Tensor) -> torch.Tensor:
    """Mean of the masked means ``(value, count)`` whose count is > 0; 0 when none is (on the device)."""
    if not vals:
        return like.new_zeros(())
    has = torch.stack([(k > 0).to(like.dtype) for _, k in vals])
    return (torch.stack([c for c, _ in vals]) * has).sum() / has.sum().clamp(min=1)


def _seen_D(points: torch.Tensor, output: str) -> torch.Tensor:
    """The D the source camera should see for target points ``(B, H, W, 3)`` -> ``(B, 1, H, W)``."""
    if output == "distance":
        return torch.sqrt((points * points).sum(-1) + 1e-12).unsqueeze(1)
    return points[..., 2].unsqueeze(1)


def _outputs(out: dict):
    return [v for k, v in out.items() if k[0] == "metres"]


def depth_net_range(net) -> tuple[float, float]:
    """(min, max) of a DepthNet, also through a DistributedDataParallel wrapper."""
    return tuple(getattr(net, "module", net).depth_range)
