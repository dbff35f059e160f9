"""A run's checkpoints: the full checkpoint of the training loop, the checks that ``last.pt`` belongs to
the run it resumes, and the loop restored from it.

``full_checkpoint`` is what ``last.pt`` holds (weights, optimiser, schedule, position, counters, RNG);
``checked_resume`` reads ``last.pt`` and refuses another camera, size or network in one line;
``restore`` loads a checkpoint into the loop. The trainer (``train/trainer.py``) decides when; the
names of the files are ``train/run_folder.py``'s.
"""

from __future__ import annotations

import warnings
from pathlib import Path

from ..errors import UserError
from ..nets.checkpoint import Checkpoint, load_checkpoint, load_weights, rng_state, set_rng_state
from . import ddp
from .config import TrainConfig


def list_or(v):
    """Lists and tuples compare as lists (a checkpoint stores lists)."""
    return list(v) if isinstance(v, list | tuple) else v


def full_checkpoint(loop, cfg: TrainConfig, camera, size: tuple[int, int], output: str, scale_ambiguous: bool,
                    cameras: list) -> Checkpoint:
    """The full (resumable) ``Checkpoint`` of ``loop`` (the trainer's ``LoopState``) now: at (``epoch``,
    ``batch``), or (``epoch`` + 1, 0) once the epoch's last batch is done. ``camera``: the run's camera
    (``size`` (W, H) pixels); ``cameras``: every training calibration (kept in ``extra``)."""
    epoch, batch_in_epoch = ((loop.epoch, loop.batch) if loop.batch < loop.steps_per_epoch
                             else (loop.epoch + 1, 0))
    return Checkpoint(
        config=cfg.to_dict(),
        camera=camera.to_dict(),
        camera_sha256=camera.geometry_sha256(),
        size=size,
        output=output,
        depth_range=(cfg.model.min_depth, cfg.model.max_depth),
        scale_ambiguous=scale_ambiguous,
        arch={
            "encoder_layers": cfg.model.encoder_layers,
            "super_resolution": cfg.ablation.super_resolution,
            "scales": list(range(cfg.loss.num_scales)),
            "pose_layers": 18,
            "camera_input": cfg.model.camera_input,
            "width": cfg.model.width,
        },
        models={"depth": ddp.unwrap(loop.depth).state_dict(), "pose": ddp.unwrap(loop.pose).state_dict()},
        optimizer=loop.opt.state_dict(),
        scheduler=loop.sched.state_dict(),
        step=loop.step,
        epoch=epoch,
        batch_in_epoch=batch_in_epoch,
        counters=dict(loop.counters),
        rng=rng_state(),  # plain data (numpy's state tuple as a dict of a tensor and numbers)
        extra={"cameras": [c.to_dict() for c in cameras]},  # every training calibration (item calib)
    )


def checked_resume(last: Path, cfg: TrainConfig, camera, size: tuple[int, int]) -> Checkpoint:
    """``last.pt`` read safely and checked against the run of ``cfg`` on ``camera`` at ``size`` (camera
    content, size, network), before anything in the run folder is written; UserError otherwise."""
    if not last.is_file():
        raise UserError("--resume: no checkpoint to resume from", last)
    ck = load_checkpoint(last, "cpu")
    if not ck.resumable:
        raise UserError("--resume: a light checkpoint (no optimiser state); resume from a last.pt", last)
    if list(ck.size) != list(size) or ck.camera_obj().geometry_sha256() != camera.geometry_sha256():
        raise UserError("--resume: the checkpoint belongs to another camera or size "
                        f"({ck.size[0]}x{ck.size[1]} {ck.camera.get('model')} '{ck.camera.get('name')}')", last)
    mine = {"encoder_layers": cfg.model.encoder_layers, "super_resolution": cfg.ablation.super_resolution,
            "scales": list(range(cfg.loss.num_scales)), "camera_input": cfg.model.camera_input,
            "width": cfg.model.width}
    diff = [f"{k} {ck.arch.get(k)!r} (now {v!r})" for k, v in mine.items() if list_or(ck.arch.get(k)) != list_or(v)]
    was = (ck.config.get("run") or {}).get("preset")
    if was and was != cfg.run.preset:
        diff.insert(0, f"preset {was!r} (now {cfg.run.preset!r})")
    if diff:
        raise UserError("--resume: the run was trained with " + ", ".join(diff)
                        + "; resume it with its own settings", last)
    return ck


def restore(ck: Checkpoint, loop) -> None:
    """Load weights, optimiser, schedule and RNG of ``ck`` into ``loop`` (the trainer's ``LoopState``);
    UserError when they do not fit."""
    path = ck.path
    depth, pose, opt, sched = loop.depth, loop.pose, loop.opt, loop.sched
    load_weights(ddp.unwrap(depth), ck.models["depth"], "depth", path)
    if "pose" not in ck.models:
        raise UserError("--resume: the checkpoint has no pose network", path)
    load_weights(ddp.unwrap(pose), ck.models["pose"], "pose", path)
    try:
        opt.load_state_dict(ck.optimizer)
    except (KeyError, ValueError, TypeError, RuntimeError, IndexError) as e:
        msg = str(e).splitlines()[0][:160] if str(e) else type(e).__name__
        raise UserError(f"--resume: the optimiser state does not fit this run: {msg}", path) from None
    old_total = ck.scheduler.get("total_steps")
    if old_total == sched.total_steps and ck.scheduler.get("kind") == getattr(sched, "kind", None):
        sched.load_state_dict(ck.scheduler)
    else:  # the run is being extended (or shortened): the one-cycle schedule for the new length
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            for _ in range(int(ck.step)):
                sched.step()
    try:
        set_rng_state(ck.rng)
    except ValueError as e:
        raise UserError(f"--resume: {e}", path) from None
