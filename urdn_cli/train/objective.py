"""The self-supervised objective: depth and pose forward passes, view synthesis, the loss terms.

Frames t−1, t, t+1 (index 0, 1, 2 of ``color``). Forward sequence: t−1 and t+1 reconstruct t
(per-pixel minimum over the two). Backward sequence: t reconstructs t−1 and t+1 (each on its own).
Poses: the pose network sees (t−1, t) and (t, t+1) and gives T_{later←earlier}; scale-aware runs
replace each translation by t/‖t‖·Δx from the odometry displacement. A source with Δx ≈ 0 (no
motion) has nothing to teach and is excluded; a step where nothing is valid is reported as empty.
L = Σ_n L_n / 2^(n−1) over the scales n = 1..4, with
L_n = photometric (forward [+ backward]) + β·smoothness + γ·cross-sequence consistency.
"""

from __future__ import annotations

import contextlib
from dataclasses import dataclass

import torch
import torch.nn.functional as F

from ..nets.output import sigmoid_to_metres
from ..nets.pose import invert_pose, pose_matrix
from . import losses as L
from .view_synthesis import BatchGeometry, WarpGeometry, warp

#: displacements below this (metres) count as "not moving"
MIN_DISPLACEMENT = 1e-3


@dataclass
class ObjectiveSettings:
    """The loss knobs from the config (weights, ablation switches)."""

    output: str = "depth"
    ssim_weight: float = 0.85
    smoothness: float = 1e-3
    consistency: float = 1e-3
    percentile: float = 95.0
    num_scales: int = 4
    backward_sequence: bool = True
    cross_sequence: bool = True
    automask: bool = True
    clipping: bool = True
    scale_aware: bool = True
    resolution: str = "full"  # or "native": each scale's loss at its own size (needs per-scale geometry)

    @classmethod
    def from_config(cls, cfg, output: str, scale_aware: bool, resolution: str | None = None) -> ObjectiveSettings:
        """``resolution``: loss.resolution resolved for the camera ("auto" alone counts as "full")."""
        return cls(
            output=output,
            ssim_weight=cfg.loss.ssim_weight,
            smoothness=cfg.loss.smoothness,
            consistency=cfg.loss.consistency,
            percentile=cfg.loss.percentile,
            num_scales=cfg.loss.num_scales,
            backward_sequence=cfg.ablation.backward_sequence,
            cross_sequence=cfg.ablation.cross_sequence,
            automask=cfg.ablation.automask,
            clipping=cfg.ablation.clipping,
            scale_aware=scale_aware,
            resolution=resolution or ("full" if cfg.loss.resolution == "auto" else cfg.loss.resolution),
        )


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


def _pose_forward(pose_net, frames: torch.Tensor):
    """Both pairs (t−1, t) and (t, t+1) through the network in one batch (DDP-friendly)."""
    pairs = torch.cat([torch.cat([frames[:, 0], frames[:, 1]], 1), torch.cat([frames[:, 1], frames[:, 2]], 1)], 0)
    return pose_net(pairs)


def _poses_from(pose_out, B: int, displacement: torch.Tensor, scale_aware: bool):
    aa, tr = pose_out
    T = pose_matrix(aa.float(), tr.float())
    if scale_aware:
        T = scale_translation(T, torch.cat([displacement[:, 0], displacement[:, 1]], 0))
    return T[:B], T[B:], (aa, tr)


def _photometric_term(recons, valids, target, identities, id_valids, s: ObjectiveSettings):
    """Min over sources, auto-mask, percentile clipping, masked mean -> (loss, mask, per-pixel)."""
    w = s.ssim_weight
    per = [L.photometric(r, target, w) for r in recons]
    loss, valid = L.min_over_sources(per, valids)
    mask = valid
    if s.automask:
        ident = [L.photometric(i, target, w) for i in identities]
        ident_min, ident_valid = L.min_over_sources(ident, id_valids)
        ident_min = torch.where(ident_valid, ident_min, torch.full_like(ident_min, L.BIG))
        mask = mask & L.automask(loss, ident_min)
    if s.clipping:
        loss = L.percentile_clip(loss, mask, s.percentile)
    value, n = L.masked_mean(loss, mask)
    return value, n, mask, loss


def compute_tensors(batch: dict, depth_net, pose_net, geom: WarpGeometry | BatchGeometry, s: ObjectiveSettings,
                    autocast=None, geoms: list[WarpGeometry | BatchGeometry] | None = None) -> dict:
    """Run the networks on ``batch`` and return the loss terms, with no host synchronisation when
    ``batch["mask_full"]`` is given (the training loader's collate sets it): every number stays a
    device tensor, ``"terms"`` {name: 0-dim tensor}, ``"valid_pixels"`` 0-dim long, ``"empty"``
    0-dim bool (``compute`` reads them back as Python numbers).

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
    native = s.resolution == "native"
    if native and (geoms is None or len(geoms) < s.num_scales):
        raise ValueError("loss.resolution = native needs the geometry of every scale")
    color, color_aug = batch["color"], batch["color_aug"]
    B, _, _, H, W = color.shape
    disp = batch["displacement"].to(color.device)
    ego = batch["mask"].to(color.device)
    need_all = s.backward_sequence or s.cross_sequence
    inputs = color_aug.transpose(0, 1).reshape(3 * B, 3, H, W) if need_all else color_aug[:, 1]
    ctx = autocast or contextlib.nullcontext
    with ctx():
        out = depth_net(inputs)
        pose_in = color_aug
        pairs_out = _pose_forward(pose_net, pose_in)
    T_a, T_b, pose_out = _poses_from(pairs_out, B, disp, s.scale_aware)  # T_{t←t−1}, T_{t+1←t}
    moving = torch.isnan(disp) | (disp > MIN_DISPLACEMENT) if s.scale_aware else torch.ones_like(disp, dtype=torch.bool)
    if "pair" in batch:  # no frame t+1: nothing to learn from the t ↔ t+1 pair
        moving = moving & torch.stack([torch.ones_like(batch["pair"], dtype=torch.bool),
                                       ~batch["pair"].to(moving.device).bool()], 1)
    mv_a = moving[:, 0].view(B, 1, 1, 1)
    mv_b = moving[:, 1].view(B, 1, 1, 1)
    frames_full = [color[:, 0], color[:, 1], color[:, 2]]
    # every ego-mask pixel usable (then no ego mask is sampled): decided on the CPU by the loader's
    # collate when it says so (``mask_full``), else read here (a host synchronisation). Area
    # downsampling keeps a full mask full and a holed one holed, so one answer serves every scale.
    mask_full = batch.get("mask_full")
    if mask_full is None:
        mask_full = bool((ego > 0.5).all())

    def frame_D(o, k):  # D of frame k (0, 1, 2) from the stacked output
        return o[k * B : (k + 1) * B] if need_all else o

    total = color.new_zeros(())
    terms: dict[str, torch.Tensor] = {}
    valid_pixels = color.new_zeros((), dtype=torch.long)
    vis: dict = {}
    for n in range(s.num_scales):
        g, frames, ego_n = geom, frames_full, ego
        sig = out[("sigmoid", n)].float()
        metres_native = sigmoid_to_metres(sig, s.output, *depth_net_range(depth_net))
        Dn = out[("metres", n)].float()
        if native and n > 0:
            g = geoms[n]
            hw = (g.size[1], g.size[0])
            Dn = metres_native
            frames = [F.interpolate(f_, size=hw, mode="area") for f_ in frames_full]
            ego_n = (F.interpolate(ego, size=hw, mode="area") > 0.999).to(ego.dtype)
        H, W = frames[1].shape[-2:]
        tgt = frames[1]
        ego_w = None if mask_full else ego_n  # no ego mask to apply: skip its sampling
        D_t = frame_D(Dn, 1) if need_all else Dn
        extra_prev = frame_D(Dn, 0) if s.cross_sequence else None
        extra_next = frame_D(Dn, 2) if s.cross_sequence else None
        # forward sequence: sources t−1 (T_{t−1←t} = T_a⁻¹) and t+1 (T_{t+1←t} = T_b) reconstruct t
        wp = warp(frames[0], D_t, invert_pose(T_a), g, s.output, ego_w, ego_w, extra_prev)
        wn = warp(frames[2], D_t, T_b, g, s.output, ego_w, ego_w, extra_next)
        vp, vn = wp["valid"] & mv_a, wn["valid"] & mv_b
        iv = ego_n > 0.5
        idv = g.ray_valid_b & iv
        photo_f, cnt, mask_f, _ = _photometric_term(
            [wp["image"], wn["image"]], [vp, vn], tgt, [frames[0], frames[2]], [idv & mv_a, idv & mv_b], s
        )
        Ln = photo_f
        valid_pixels += cnt
        consist_vals = []
        if s.cross_sequence:
            for w_, v_ in ((wp, vp), (wn, vn)):
                seen = _seen_D(w_["points"], s.output)
                consist_vals.append(L.consistency(seen, w_["extra"], v_))
        photo_b = color.new_zeros(())
        if s.backward_sequence:
            D_prev, D_next = frame_D(Dn, 0), frame_D(Dn, 2)
            # t reconstructs t−1 (T_{t←t−1} = T_a) and t+1 (T_{t←t+1} = T_b⁻¹), each on its own
            for D_k, T_k, tgt_k, mv in ((D_prev, T_a, frames[0], mv_a), (D_next, invert_pose(T_b), frames[2], mv_b)):
                wk = warp(tgt, D_k, T_k, g, s.output, ego_w, ego_w, frame_D(Dn, 1) if s.cross_sequence else None)
                vk = wk["valid"] & mv
                pb, cb, _, _ = _photometric_term([wk["image"]], [vk], tgt_k, [tgt], [idv & mv], s)
                photo_b = photo_b + pb / 2
                valid_pixels += cb
                if s.cross_sequence:
                    consist_vals.append(L.consistency(_seen_D(wk["points"], s.output), wk["extra"], vk))
            Ln = Ln + photo_b
        # smoothness on the native-resolution inverse depth of every frame used as a target
        # (frames are already at this scale's size when it is scored natively)
        imgs_n = torch.cat(frames, 0) if need_all else frames[1]
        if imgs_n.shape[-2:] != sig.shape[-2:]:
            imgs_n = F.interpolate(imgs_n, size=sig.shape[-2:], mode="area")
        if s.backward_sequence or not need_all:
            smooth = L.smoothness(1.0 / metres_native, imgs_n)
        else:
            smooth = L.smoothness(1.0 / frame_D(metres_native, 1), frame_D(imgs_n, 1))
        Ln = Ln + s.smoothness * smooth
        consist = _mean_of_nonempty(consist_vals, color)
        Ln = Ln + s.consistency * consist
        total = total + Ln / (2**n)
        for name, v in (("photo", photo_f), ("photo_bwd", photo_b), ("smooth", smooth), ("consist", consist)):
            terms[name] = terms.get(name, 0.0) + v.detach() / (2**n)
        if n == 0:
            vis = {"depth": D_t.detach(), "recon": wp["image"].detach(), "mask": mask_f.detach()}
    empty = (valid_pixels == 0) | ~torch.isfinite(total)
    # an empty step's loss is a finite, differentiable zero so every caller can treat the step
    # uniformly (touching every output of both networks, so DistributedDataParallel sees all
    # gradients); chosen on the device, without reading ``empty`` on the host
    touched = [*_outputs(out), *pose_out]
    zero = sum((p.float().sum() * 0.0 for p in touched), color.new_zeros(()))
    total = torch.where(empty, zero, total)
    terms["loss"] = total.detach()
    return {"loss": total, "terms": terms, "valid_pixels": valid_pixels, "empty": empty, "moving": moving, **vis}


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
