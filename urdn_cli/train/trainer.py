"""The training loop: data, LUT, networks, Ranger + one-cycle, logging, samples, validation,
atomic checkpoints and exact resume.

Determinism: every step reseeds torch/numpy/random from (seed, step, rank) before its batch is
built, and the batch order comes from ``DistributedSampler(seed, epoch)``; so a run resumed from
``last.pt`` at step k draws the same batches and augmentations as one that never stopped (checked
by the resume-equality test). Checkpoints are written to a temporary name and renamed.
"""

from __future__ import annotations

import json
import random
import time
import warnings
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import torch

from ..cameras import Camera
from ..errors import UserError
from ..fsutil import atomic_path, remove_stale_in, write_text_atomic
from ..locking import exclusive
from ..nets import DepthNet, PoseNet, default_output, load_pretrained
from ..nets.checkpoint import FORMAT as CHECKPOINT_FORMAT
from ..nets.checkpoint import (
    SCHEMA_VERSION,
    Checkpoint,
    check_plain,
    load_checkpoint,
    load_weights,
    rng_state,
    set_rng_state,
    to_plain,
)
from . import ddp
from .config import TrainConfig
from .objective import ObjectiveSettings, compute_tensors
from .optim import one_cycle, ranger
from .samples import write_sample
from .step import StepCounters, all_ranks, apply_step, grads_finite, make_capturable
from .table_bank import TableBank
from .validate import validate
from .view_synthesis import WarpGeometry


@dataclass
class TrainData:
    """What the loop trains on: ``train`` (and ``val``) datasets with the MonoDataset item layout, the
    ``camera`` at the training size, and the dataset ``root`` (for ground truth files) when on disk.
    ``cameras``: every training calibration at the training size, indexed by an item's ``calib``
    (default: ``[camera]``; one camera means every sample is warped with it)."""

    train: torch.utils.data.Dataset
    camera: Camera
    val: torch.utils.data.Dataset | None = None
    root: Path | None = None
    raw: bool = True
    cameras: list[Camera] | None = None

    def __post_init__(self) -> None:
        if not self.cameras:
            self.cameras = [self.camera]

    @property
    def has_odometry(self) -> bool:
        return bool(getattr(self.train, "has_odometry", True))


def resolve_device(name: str) -> torch.device:
    if name == "auto":
        return torch.device("cuda" if torch.cuda.is_available() else "cpu")
    if name.startswith("cuda") and not torch.cuda.is_available():
        raise UserError(f"run.device = {name!r} but CUDA is not available")
    return torch.device(name)


def seed_everything(seed: int) -> None:
    random.seed(seed)
    np.random.seed(seed % (2**32))  # noqa: NPY002 - the legacy global RNG is what datasets use
    torch.manual_seed(seed)


def step_seed(seed: int, step: int, rank: int) -> int:
    return (seed * 1_000_003 + step * 7919 + rank * 104_729) % (2**31 - 1)


LEARN_CHECK_STEPS = 10  # a fresh run whose first steps (up to this many) are all skipped stops


def list_or(v):
    """Lists and tuples compare as lists (a checkpoint stores lists)."""
    return list(v) if isinstance(v, list | tuple) else v


def collate(items: list[dict]) -> dict:
    return torch.utils.data.default_collate(items)


class CachedDataset(torch.utils.data.Dataset):
    """Memoises a dataset's items (for datasets whose items never change: no augmentation)."""

    def __init__(self, base):
        self.base = base
        self.cache: dict[int, dict] = {}
        self.camera = getattr(base, "camera", None)
        self.has_odometry = getattr(base, "has_odometry", True)

    def __len__(self) -> int:
        return len(self.base)

    def __getitem__(self, i: int) -> dict:
        if i not in self.cache:
            self.cache[i] = self.base[i]
        return self.cache[i]


def read_metrics(path: Path) -> list[dict]:
    """Parsed lines of metrics.jsonl (a torn last line from a kill is dropped)."""
    out = []
    if path.is_file():
        for line in path.read_text().splitlines():
            try:
                out.append(json.loads(line))
            except json.JSONDecodeError:
                continue
    return out


class Trainer:
    """``Trainer(cfg, run_dir, data).run()`` trains and returns a summary dict.

    ``resume=True`` continues from ``run_dir/checkpoints/last.pt``. ``stop_after`` (steps) ends the
    run early after writing ``last.pt`` (used to test resumption). Display is the caller's, through
    callbacks on the main rank: ``on_step(done, total)`` after every optimiser step, ``on_log(record)``
    with each metrics.jsonl step record (step, epoch, lr, loss terms, img_per_s, …) and
    ``on_validate(report, epoch)`` with each validation report (``train/validate.py``); the trainer
    itself prints nothing (``urdn train`` draws its bar from them, ``cli/train.py``). ``deadline`` (a
    time on ``clock``, seconds) ends the run cleanly at the first step that finishes past it, whatever the
    steps cost: the final validation and ``last.pt`` as at the schedule's end (``deadline_reached``)."""

    def __init__(
        self,
        cfg: TrainConfig,
        run_dir: str | Path,
        data: TrainData,
        resume: bool = False,
        on_step: Callable[[int, int], None] | None = None,
        on_log: Callable[[dict], None] | None = None,
        on_validate: Callable[[dict, int], None] | None = None,
        deadline: float | None = None,
        clock: Callable[[], float] = time.monotonic,
    ):
        self.cfg = cfg
        self.on_step, self.on_log, self.on_validate = on_step, on_log, on_validate
        self.deadline, self.clock = deadline, clock
        self.run_dir = Path(run_dir)
        self.data = data
        self.resume = resume
        self.device = resolve_device(cfg.run.device)
        self.dist = ddp.setup(self.device.type)
        if self.device.type == "cuda" and self.dist.enabled:
            self.device = torch.device("cuda", self.dist.local_rank)
        self.camera = data.camera
        self.size = (self.camera.width, self.camera.height)
        self.output = default_output(self.camera.model) if cfg.model.output == "auto" else cfg.model.output
        self.scale_ambiguous = not data.has_odometry
        # loss.resolution = auto: each scale at its own size for fisheye models (their near field moves
        # too far between frames for a full-resolution loss), at full size otherwise (the paper's way)
        wide = any(c.spec.wide for c in data.cameras)
        self.loss_resolution = (("native" if wide else "full") if cfg.loss.resolution == "auto"
                                else cfg.loss.resolution)
        self.use_amp = self.device.type == "cuda" and cfg.run.amp
        self.channels_last = self.device.type == "cuda" and cfg.run.channels_last
        if cfg.data.cache and not cfg.data.augment and not isinstance(data.train, CachedDataset):
            data.train = CachedDataset(data.train)
        if data.val is not None and not isinstance(data.val, CachedDataset):
            data.val = CachedDataset(data.val)
        self._gt_cache: dict = {}
        self._last_val_step = -1
        self.ckpt_dir = self.run_dir / "checkpoints"
        self.metrics_path = self.run_dir / "metrics.jsonl"

    # ----- setup -----
    def _geometry(self) -> WarpGeometry:
        """The table bank: one table per distinct training calibration (``table_bank.TableBank``)."""
        native = self.loss_resolution == "native"
        # every scale's own rays when each scale is scored at its own size (loss.resolution = native)
        scales = self.cfg.loss.num_scales if native else 1
        self.bank = TableBank.build(self.data.cameras, self.size, scales, Path(self.cfg.data.luts), self.device)
        self.geoms = self.bank.geoms[0]
        return self.geoms[0]

    def _models(self):
        cfg = self.cfg
        seed_everything(cfg.run.seed)
        depth = DepthNet(
            cfg.model.encoder_layers,
            self.output,
            (cfg.model.min_depth, cfg.model.max_depth),
            cfg.ablation.super_resolution,
            tuple(range(cfg.loss.num_scales)),
        )
        pose = PoseNet(18)
        from ..nets.encoder import pretrained_files

        # the depth and the (ResNet-18) pose encoder start from their own weights; "imagenet" is
        # torchvision's file in the torch hub cache (one line saying what to download when absent)
        depth_w, pose_w = pretrained_files(cfg.model.pretrained, cfg.model.pose_pretrained, cfg.model.encoder_layers)
        if depth_w is not None:
            load_pretrained(depth.encoder, depth_w)
        if pose_w is not None:
            load_pretrained(pose.encoder, pose_w)
        depth, pose = depth.to(self.device), pose.to(self.device)
        if self.channels_last:
            depth = depth.to(memory_format=torch.channels_last)
            pose = pose.to(memory_format=torch.channels_last)
        return depth, pose

    def resolved(self) -> dict:
        return {
            "size": list(self.size),
            "output": self.output,
            "camera_model": self.camera.model,
            "camera_name": self.camera.name,
            "calibrations": len(self.data.cameras),
            "scale_ambiguous": self.scale_ambiguous,
            "loss_resolution": self.loss_resolution,
            "world_size": self.dist.world_size,
            "device": str(self.device),
            "amp_bf16": self.use_amp,
            "channels_last": self.channels_last,
        }

    # ----- checkpoints -----
    def _state(self, depth, pose, opt, sched, step, epoch, batch_in_epoch, counters) -> dict:
        cfg = self.cfg
        return {
            "format": CHECKPOINT_FORMAT,
            "schema_version": SCHEMA_VERSION,
            "camera_sha256": self.camera.geometry_sha256(),
            "config": cfg.to_dict(),
            "camera": self.camera.to_dict(),
            "cameras": [c.to_dict() for c in self.data.cameras],  # every training calibration (item calib)
            "size": list(self.size),
            "output": self.output,
            "depth_range": [cfg.model.min_depth, cfg.model.max_depth],
            "scale_ambiguous": self.scale_ambiguous,
            "arch": {
                "encoder_layers": cfg.model.encoder_layers,
                "super_resolution": cfg.ablation.super_resolution,
                "scales": list(range(cfg.loss.num_scales)),
                "pose_layers": 18,
            },
            "models": {"depth": ddp.unwrap(depth).state_dict(), "pose": ddp.unwrap(pose).state_dict()},
            "optimizer": opt.state_dict(),
            "scheduler": sched.state_dict(),
            "step": step,
            "epoch": epoch,
            "batch_in_epoch": batch_in_epoch,
            "counters": dict(counters),
            "rng": rng_state(),  # plain data (numpy's state tuple as a dict of a tensor and numbers)
        }

    def _save(self, state: dict, *names: str) -> None:
        """Write ``state`` (plain data only) under each name atomically; beside ``last.pt`` also the
        small ``model.pt`` (depth weights, camera, size, config, arch: what predict, eval and export need)."""
        if not self.dist.is_main:
            return
        state = to_plain(state)  # numpy scalars or arrays (a camera's extrinsics) as numbers and tensors
        check_plain(state)
        for name in names:
            with atomic_path(self.ckpt_dir / name, suffix=".pt") as tmp:
                torch.save(state, tmp)
            if name == "last.pt":
                model = {k: v for k, v in state.items() if k not in ("optimizer", "scheduler", "rng")}
                model["models"] = {"depth": state["models"]["depth"]}
                with atomic_path(self.ckpt_dir / "model.pt", suffix=".pt") as tmp:
                    torch.save(model, tmp)

    def _save_epoch(self, state: dict, epoch: int) -> None:
        """``epoch_NNN.pt``: the weights, config and step (no optimiser state: a quarter of the size;
        resume from ``last.pt``). Only the newest ``run.keep_epochs`` are kept (0 keeps all)."""
        light = {k: v for k, v in state.items() if k not in ("optimizer", "scheduler", "rng")}
        self._save(light, f"epoch_{epoch:03d}.pt")
        keep = self.cfg.run.keep_epochs
        if self.dist.is_main and keep:
            for old in sorted(self.ckpt_dir.glob("epoch_*.pt"))[:-keep]:
                old.unlink(missing_ok=True)

    # ----- logging -----
    def _log(self, record: dict) -> None:
        """One metrics.jsonl line; its scalars also to TensorBoard when installed (train/logging.py)."""
        if not self.dist.is_main:
            return
        self._logger().write(record)

    def _logger(self):
        if getattr(self, "_runlog", None) is None:
            from .logging import RunLog

            # a resumed run drops the TensorBoard events after its checkpoint, as metrics.jsonl
            self._runlog = RunLog(self.run_dir, self.dist.is_main, purge_step=getattr(self, "_purge_step", None))
        return self._runlog

    def _truncate_metrics(self, step: int) -> None:
        """Drop metrics lines written after the checkpoint we resume from (and any torn line)."""
        if not self.dist.is_main or not self.metrics_path.exists():
            return
        self._purge_step = step + 1
        keep = [r for r in read_metrics(self.metrics_path) if r.get("step", 0) <= step]
        write_text_atomic(self.metrics_path, "".join(json.dumps(r) + "\n" for r in keep))

    # ----- the loop -----
    def run(self, stop_after: int | None = None) -> dict:
        """Train (holding the run folder's lock on the main rank: one writer per run folder); the process
        group that this trainer's ``ddp.setup`` created is destroyed when the run ends."""
        try:
            if not self.dist.is_main:
                return self._run(stop_after)
            with exclusive(self.run_dir, "run folder"):
                return self._run(stop_after)
        finally:
            ddp.cleanup(self.dist)

    def _check_learning(self, counters, step: int) -> None:
        """Stop (one line) when every step so far was skipped: the input has nothing to train on."""
        c = dict(counters)
        if c.get("skipped_steps", 0) < step:
            return
        why = ("no pixel passed the masks: static frames, no overlap between frames, or a calibration "
               "that does not fit the images" if c.get("empty_steps", 0) == step
               else "the loss or its gradients were not finite")
        raise UserError(f"the first {step} training step(s) were all skipped ({why}); nothing was learned",
                        self.data.root or self.run_dir)

    def _resume_checkpoint(self, last: Path) -> Checkpoint:
        """``last.pt`` read safely and checked against this run (camera content, size, network),
        before anything in the run folder is written; UserError otherwise."""
        if not last.is_file():
            raise UserError("--resume: no checkpoint to resume from", last)
        ck = load_checkpoint(last, "cpu")
        if not ck.resumable:
            raise UserError("--resume: a light checkpoint (no optimiser state); resume from a last.pt", last)
        if list(ck.size) != list(self.size) or ck.camera_obj().geometry_sha256() != self.camera.geometry_sha256():
            raise UserError("--resume: the checkpoint belongs to another camera or size "
                            f"({ck.size[0]}x{ck.size[1]} {ck.camera.get('model')} '{ck.camera.get('name')}')", last)
        cfg = self.cfg
        mine = {"encoder_layers": cfg.model.encoder_layers, "super_resolution": cfg.ablation.super_resolution,
                "scales": list(range(cfg.loss.num_scales))}
        diff = [f"{k} {ck.arch.get(k)!r} (now {v!r})" for k, v in mine.items() if list_or(ck.arch.get(k)) != list_or(v)]
        was = (ck.config.get("run") or {}).get("preset")
        if was and was != cfg.run.preset:
            diff.insert(0, f"preset {was!r} (now {cfg.run.preset!r})")
        if diff:
            raise UserError("--resume: the run was trained with " + ", ".join(diff)
                            + "; resume it with its own settings", last)
        return ck

    def _restore(self, ck: Checkpoint, depth, pose, opt, sched) -> None:
        """Load weights, optimiser, schedule and RNG of ``ck``; UserError when they do not fit."""
        path = ck.path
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
        if old_total == sched.total_steps:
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

    def _run(self, stop_after: int | None = None) -> dict:
        cfg = self.cfg
        d = self.dist
        ck = self._resume_checkpoint(self.ckpt_dir / "last.pt") if self.resume else None
        if not self.resume and (self.ckpt_dir / "last.pt").exists():  # checked again under the run folder's lock
            raise UserError("this run folder already holds a run; pass --resume or choose another --run-dir",
                            self.run_dir)
        if d.is_main:
            self.run_dir.mkdir(parents=True, exist_ok=True)
            # temporaries of writes cut short by a kill (the real files are whole): ours, and the old mkstemp ones
            for stale in self.ckpt_dir.glob(".*.pt") if self.ckpt_dir.is_dir() else ():
                stale.unlink(missing_ok=True)
            for folder in (self.run_dir, self.run_dir / "samples"):  # .NAME.tmp-PID-* of dead processes
                remove_stale_in(folder)
        geom = self._geometry()
        depth, pose = self._models()
        self.depth, self.pose = depth, pose  # the trained networks, for callers (and the DDP test)
        params = list(depth.parameters()) + list(pose.parameters())
        opt = ranger(params, cfg.optim.lr, cfg.optim.weight_decay, cfg.optim.lookahead_k, cfg.optim.lookahead_alpha)
        bs = cfg.optim.batch_size
        # batches in DataLoader workers: DistributedSampler's order, a seed per sample (train/loader.py)
        from .loader import TrainLoader, resolve_workers

        workers = resolve_workers(cfg.data.workers, cached=isinstance(self.data.train, CachedDataset))
        loader = TrainLoader(self.data.train, bs, cfg.run.seed, d.rank, d.world_size, workers,
                             pin_memory=self.device.type == "cuda")
        self.workers = workers
        steps_per_epoch = len(loader)
        if steps_per_epoch == 0:
            raise UserError(
                f"the training split has {len(self.data.train)} samples: too few for batch size {bs}"
                + (f" on {d.world_size} processes" if d.enabled else "")
            )
        total = cfg.optim.epochs * steps_per_epoch
        if cfg.optim.max_steps:
            total = min(total, cfg.optim.max_steps)
        from .config import schedule_problem

        problem = schedule_problem(total, cfg.optim.pct_start)
        if problem is not None:
            raise UserError(f"{problem} (this run has {total} steps: {cfg.optim.epochs} epoch(s) of {steps_per_epoch})")
        sched = one_cycle(
            opt, cfg.optim.lr, total, cfg.optim.pct_start, cfg.optim.div_factor, cfg.optim.final_div_factor
        )
        step, epoch, start_b = 0, 0, 0
        counters = StepCounters(self.device)  # on the device: read when logged or saved
        last = self.ckpt_dir / "last.pt"
        if ck is not None:
            self._restore(ck, depth, pose, opt, sched)
            step, epoch, start_b = ck.step, ck.epoch, ck.batch_in_epoch
            counters.update(ck.counters)
        if d.is_main:  # every check passed: now the run folder is written
            write_text_atomic(self.run_dir / "config.toml", cfg.to_toml(self.resolved()))
        if ck is not None:
            self._truncate_metrics(step)
            old_total = ck.scheduler.get("total_steps")
            if old_total != sched.total_steps:
                self._log({"step": step, "note": f"schedule length changed from {old_total} to {total} steps"})
            if start_b == 0 and epoch > 0 and not (self.ckpt_dir / f"epoch_{epoch:03d}.pt").is_file():
                # the end-of-epoch checkpoint's write was cut short by a kill: write it again
                self._save_epoch(self._state(depth, pose, opt, sched, step, epoch, 0, counters), epoch)
        make_capturable(opt, self.device)  # RAdam's step counts on the GPU: the guarded step needs no host read
        depth_m, pose_m = ddp.wrap(depth, d, self.device), ddp.wrap(pose, d, self.device)
        depth_m.train()
        pose_m.train()
        settings = ObjectiveSettings.from_config(cfg, self.output, scale_aware=not self.scale_ambiguous,
                                                 resolution=self.loss_resolution)
        autocast = (lambda: torch.autocast("cuda", dtype=torch.bfloat16)) if self.use_amp else None
        last_val = None
        self._t_log, self._n_log, self._wait = time.perf_counter(), 0, 0.0
        stopped = timed_out = False
        try:
            while step < total and epoch < cfg.optim.epochs and not stopped and not timed_out:
                batches = loader.epoch(epoch, start_b)
                b = start_b
                while b < steps_per_epoch and step < total and not stopped and not timed_out:
                    self._train_step(
                        self._next_batch(batches),
                        depth_m,
                        pose_m,
                        geom,
                        settings,
                        autocast,
                        opt,
                        sched,
                        params,
                        counters,
                        step,
                        epoch,
                    )
                    step += 1
                    b += 1
                    if ck is None and step == min(total, LEARN_CHECK_STEPS):
                        self._check_learning(counters, step)
                    pos = (epoch, b) if b < steps_per_epoch else (epoch + 1, 0)
                    stopped = stop_after is not None and step >= stop_after
                    timed_out = self._past_deadline()
                    if step % cfg.run.checkpoint_every == 0 or stopped:
                        self._save(self._state(depth, pose, opt, sched, step, *pos, counters), "last.pt")
                if b < steps_per_epoch:
                    start_b = b  # stopped or out of steps mid-epoch
                    break
                # end of epoch: validation and the per-epoch checkpoint
                last_val = self._validate(depth_m, step, epoch) or last_val
                epoch += 1
                start_b = 0
                state = self._state(depth, pose, opt, sched, step, epoch, 0, counters)
                self._save(state, "last.pt")
                self._save_epoch(state, epoch)
            if not stopped:
                if last_val is None or last_val.get("step") != step:
                    last_val = self._validate(depth_m, step, epoch, final=True) or last_val
                self._save(self._state(depth, pose, opt, sched, step, epoch, start_b, counters), "last.pt")
        finally:
            loader.close()
            if getattr(self, "_runlog", None) is not None:
                self._runlog.close()
                self._runlog = None
            ddp.barrier(d)
        return {
            "run_dir": str(self.run_dir),
            "steps": step,
            "total_steps": total,
            "epochs_done": epoch,
            "output": self.output,
            "size": list(self.size),
            "scale_ambiguous": self.scale_ambiguous,
            **counters,
            "validation": last_val,
            "checkpoint": str(last),
            "stopped_early": stopped,
            "deadline_reached": timed_out,
        }

    def _past_deadline(self) -> bool:
        """Whether ``deadline`` has passed (on any rank, so that all ranks stop at the same step)."""
        if self.deadline is None:
            return False
        return ddp.any_flag(self.clock() >= self.deadline, self.dist, self.device)

    def _next_batch(self, it) -> dict:
        """The next batch of the epoch's iterator; the time spent waiting for it is counted."""
        t = time.perf_counter()
        batch = next(it)
        self._wait += time.perf_counter() - t
        return batch

    def _train_step(
        self, batch, depth_m, pose_m, geom, settings, autocast, opt, sched, params, counters, step, epoch,
    ) -> None:
        cfg, d = self.cfg, self.dist
        seed_everything(step_seed(cfg.run.seed, step, d.rank))
        geoms = self.bank.for_batch(batch.get("calib"))  # each sample its own calibration (read on the CPU)
        batch = {k: (v.to(self.device, non_blocking=True) if torch.is_tensor(v) else v) for k, v in batch.items()}
        opt.zero_grad()
        # no host synchronisation from here to the logging below (tests/train/test_no_sync.py)
        res = compute_tensors(batch, depth_m, pose_m, geoms[0], settings, autocast, geoms)
        res["loss"].backward()
        # a step with nothing to learn or a non-finite gradient is skipped on the device (train/step.py)
        ok = all_ranks(~res["empty"] & grads_finite(params), d)
        if cfg.optim.grad_clip:
            torch.nn.utils.clip_grad_norm_(params, cfg.optim.grad_clip)
        apply_step(opt, ok)
        counters.add(ok, res["empty"])
        lr = sched.get_last_lr()[0]
        with warnings.catch_warnings():  # a skipped first step is deliberate: keep the schedule on the step count
            warnings.filterwarnings("ignore", message="Detected call of `lr_scheduler.step", category=UserWarning)
            sched.step()
        done = step + 1
        self._n_log += cfg.optim.batch_size * d.world_size
        rec = None
        if done % cfg.run.log_every == 0 or done == sched.total_steps:
            dt = time.perf_counter() - self._t_log
            rec = {
                "step": done,
                "epoch": epoch,
                "lr": lr,
                **{k: float(v) for k, v in res["terms"].items()},
                "img_per_s": self._n_log / max(dt, 1e-9),
                "data_wait": self._wait / max(dt, 1e-9),  # share of the wall time spent waiting for batches
                **counters,
            }
            self._log(rec)
            self._t_log, self._n_log, self._wait = time.perf_counter(), 0, 0.0
        if self.on_step is not None and d.is_main:
            self.on_step(done, sched.total_steps)
        if rec is not None and self.on_log is not None and d.is_main:
            self.on_log(rec)
        if d.is_main and (done % cfg.run.sample_every == 0 or done == 1):
            self._sample(batch, res, done)

    def _validate(self, depth_m, step: int, epoch: int, final: bool = False) -> dict | None:
        cfg, d = self.cfg, self.dist
        val = None
        due = final or not cfg.run.val_every_steps or step - self._last_val_step >= cfg.run.val_every_steps
        if cfg.run.validate and self.data.val is not None and d.is_main and due:
            self._last_val_step = step
            val = validate(
                depth_m,
                self.data.val,
                self.output,
                (cfg.model.min_depth, cfg.model.max_depth),
                self.device,
                cfg.run.val_max_images,
                self.data.root,
                self.data.raw,
                self._gt_cache,
            )
            if val is not None:
                val["step"] = step
                self._log({"step": step, "epoch": epoch, "val": val, **({"final": True} if final else {})})
                if self.on_validate is not None:
                    self.on_validate(val, epoch)
        ddp.barrier(d)
        return val

    def _sample(self, batch, res, step) -> None:
        try:
            write_sample(
                self.run_dir / "samples" / f"step_{step:06d}.png",
                batch["color"][0, 1],
                res["depth"][0],
                res["recon"][0],
                res["mask"][0].float(),
                f"step {step}",
            )
            self._logger().images(step, batch["color"][0, 1], res["depth"][0], res["recon"][0])
        except (OSError, ValueError) as e:  # a sample is never worth stopping a run
            self._log({"step": step, "warning": f"sample not written: {e}"})


# the datasets a run reads live in urdn_cli.data (kept importable from here)
from ..data.training import native_camera, open_training_data  # noqa: E402, F401
