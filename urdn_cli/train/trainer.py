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
from contextlib import AbstractContextManager
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import torch

from ..errors import UserError
from ..fsutil import remove_stale_in, write_text_atomic
from ..locking import exclusive
from ..nets import DepthNet, PoseNet, load_pretrained
from ..nets.checkpoint import Checkpoint
from ..nets.output import run_output
from ..strictjson import dumps
from . import ddp
from .checkpointing import checked_resume, full_checkpoint, restore
from .config import ConfigError, TrainConfig, pretrained_width_problem
from .loader import TrainLoader, resolve_workers
from .objective import ObjectiveSettings, compute_tensors
from .optim import TimedOneCycle, one_cycle, ranger
from .run_folder import LAST, RunFolder, epoch_name
from .samples import write_sample
from .step import StepCounters, all_ranks, apply_step, grads_finite, make_capturable
from .table_bank import TableBank
from .training_data import TrainData
from .validate import validate
from .view_synthesis import WarpGeometry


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


@dataclass
class LoopState:
    """What the training loop carries from step to step (``Trainer._setup`` builds it at step 0,
    ``Trainer._resume`` moves it to a checkpoint's position, ``Trainer._arm`` readies it).

    ``depth``/``pose``: the networks (what checkpoints save); ``depth_m``/``pose_m``: the same, wrapped
    for DistributedDataParallel (what the step runs). ``step``: optimiser steps done; ``epoch`` and
    ``batch``: the position in the epoch order (``batch`` = ``steps_per_epoch`` once an epoch's last
    step is done, until the epoch ends). ``total``: the schedule's steps. ``t_log``, ``n_log``,
    ``wait``: since the last log line, its start (``perf_counter``), images trained, seconds spent
    waiting for batches."""

    depth: torch.nn.Module
    pose: torch.nn.Module
    params: list[torch.nn.Parameter]
    opt: torch.optim.Optimizer
    sched: torch.optim.lr_scheduler.LRScheduler
    loader: TrainLoader
    geom: WarpGeometry
    counters: StepCounters
    steps_per_epoch: int
    total: int
    stop_after: int | None = None  # end after writing last.pt at this step (tests of resumption)
    step: int = 0
    epoch: int = 0
    batch: int = 0
    resumed: bool = False
    depth_m: torch.nn.Module | None = None
    pose_m: torch.nn.Module | None = None
    settings: ObjectiveSettings | None = None
    autocast: Callable[[], AbstractContextManager] | None = None
    last_val: dict | None = None
    stopped: bool = False
    timed_out: bool = False
    t_log: float = 0.0
    n_log: int = 0
    wait: float = 0.0

    @property
    def running(self) -> bool:
        """Steps are left and neither ``stop_after`` nor the deadline ended the run."""
        return self.step < self.total and not self.stopped and not self.timed_out


class Trainer:
    """``Trainer(cfg, run_dir, data).run()`` trains and returns a summary dict.

    ``resume=True`` continues from ``run_dir/checkpoints/last.pt``. ``stop_after`` (steps) ends the
    run early after writing ``last.pt`` (used to test resumption). Display is the caller's, through
    callbacks on the main rank: ``on_step(done, total)`` after every optimiser step, ``on_log(record)``
    with each metrics.jsonl step record (step, epoch, lr, loss terms, img_per_s, …) and
    ``on_validate(report, epoch)`` with each validation report (``train/validate.py``); the trainer
    itself prints nothing (``urdn train`` draws its bar from them, ``cli/train.py``). ``deadline`` (a
    time on ``clock``, seconds) ends the run cleanly after the last step that the previous step's time
    says ends before it (at the first past it when that is the first step), whatever the steps cost: the
    final validation and ``last.pt`` as at the schedule's end (``deadline_reached``); with a
    deadline the one-cycle learning rate follows the share of the time to it that has passed
    (``optim.TimedOneCycle``), so the run anneals by the deadline whatever its steps cost. Without one the
    schedule is torch's ``OneCycleLR`` on the step count."""

    def __init__(
        self,
        cfg: TrainConfig,
        run_dir: str | Path,
        data: TrainData,
        resume: bool = False,
        on_step: Callable[[int, int], None] | None = None,
        on_log: Callable[[dict], None] | None = None,
        on_validate: Callable[[dict, int], None] | None = None,
        on_start: Callable[[], None] | None = None,
        deadline: float | None = None,
        clock: Callable[[], float] = time.monotonic,
    ):
        self.cfg = cfg
        self.on_step, self.on_log, self.on_validate = on_step, on_log, on_validate
        self.on_start = on_start  # after the set-up, before the first step (main rank): urdn train's header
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
        # auto: distance when the run spans several lens families, else the first camera's (nets/output.py)
        self.output = (run_output([c.model for c in data.cameras]) if cfg.model.output == "auto"
                       else cfg.model.output)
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
        self.folder = RunFolder(self.run_dir)  # the names in the run folder (train/run_folder.py)
        self.ckpt_dir = self.folder.checkpoints
        self.metrics_path = self.folder.metrics

    # ----- setup -----
    def _geometry(self) -> WarpGeometry:
        """The table bank: one table per distinct training calibration (``table_bank.TableBank``)."""
        native = self.loss_resolution == "native"
        # every scale's own rays when each scale is scored at its own size (loss.resolution = native)
        scales = self.cfg.loss.num_scales if native else 1
        self.bank = TableBank.build(self.data.cameras, self.size, scales, Path(self.cfg.data.luts), self.device,
                                    table=Path(self.cfg.data.lut) if self.cfg.data.lut else None)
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
            init_depth=cfg.model.init_depth,
            camera_input=cfg.model.camera_input,
            width=cfg.model.width,
        )
        pose = PoseNet(18, camera_input=cfg.model.camera_input, width=cfg.model.width)
        from ..nets.encoder import pretrained_files

        problem = pretrained_width_problem(cfg.model)  # what `urdn train` refuses, for a config built in code
        if problem is not None:
            raise ConfigError(problem)

        # the depth and the (ResNet-18) pose encoder start from their own weights; "imagenet" is
        # torchvision's file in the torch hub cache (one line saying what to download when absent)
        depth_w, pose_w = pretrained_files(cfg.model.pretrained, cfg.model.pose_pretrained, cfg.model.encoder_layers)
        if depth_w is not None:
            load_pretrained(depth.encoder, depth_w)
        if pose_w is not None:
            load_pretrained(pose.encoder, pose_w)
        depth, pose = depth.to(self.device), pose.to(self.device)
        if cfg.model.camera_input != "none":  # the maps of the run's own table (train/camera_input.py)
            from .camera_input import bind_run_camera

            self.camera_bank = bind_run_camera(depth, pose, cfg, self.data.cameras, self.size, self.device)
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
            # the ray table of each calibration, by file and content (once the run has built them)
            **({"tables": self.bank.files()} if getattr(self, "bank", None) is not None else {}),
            # data.sampler = camera (train/camera_sampler.py): named only when it is not the uniform order
            **({"sampler": "camera"} if getattr(self, "sampler_weights", None) is not None else {}),
        }

    # ----- checkpoints -----
    def _checkpoint(self, loop: LoopState) -> Checkpoint:
        """The full (resumable) checkpoint of ``loop`` now (``checkpointing.full_checkpoint``)."""
        return full_checkpoint(loop, self.cfg, self.camera, self.size, self.output, self.scale_ambiguous,
                               self.data.cameras)

    def _save(self, ck: Checkpoint, *names: str) -> None:
        """Write ``ck`` under each name (``Checkpoint.save``: plain data, atomically); beside ``last.pt``
        also the small ``model.pt`` (``ck.light(pose=False)``: depth weights, camera, size, config, arch:
        what predict, eval and export need)."""
        if not self.dist.is_main:
            return
        self._open_run_folder()
        for name in names:
            ck.save(self.ckpt_dir / name)
            if name == LAST:
                ck.light(pose=False).save(self.folder.model)

    def _save_epoch(self, ck: Checkpoint, epoch: int) -> None:
        """``epoch_NNN.pt``: ``ck.light()``, the weights, config and step (no optimiser state: a quarter of
        the size; resume from ``last.pt``). Only the newest ``run.keep_epochs`` are kept (0 keeps all)."""
        self._save(ck.light(), epoch_name(epoch))
        keep = self.cfg.run.keep_epochs
        if self.dist.is_main and keep:
            for old in self.folder.epochs()[:-keep]:
                old.unlink(missing_ok=True)

    # ----- logging -----
    def _log(self, record: dict) -> None:
        """One metrics.jsonl line; its scalars also to TensorBoard when installed (train/logging.py)."""
        if not self.dist.is_main:
            return
        self._logger().write(record)

    def _logger(self):
        if getattr(self, "_runlog", None) is None:
            self._open_run_folder()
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
        write_text_atomic(self.metrics_path, "".join(dumps(r) + "\n" for r in keep))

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

    def _run(self, stop_after: int | None = None) -> dict:
        """The stages of a run: check what it resumes from, set up (``_setup``), resume or start
        (``_resume``), then epoch after epoch (``_epoch``) and the final validation and checkpoint."""
        ck = self._resume_checkpoint(self.folder.last) if self.resume else None
        if not self.resume and self.folder.last.exists():  # checked again under the run folder's lock
            raise UserError("this run folder already holds a run; pass --resume or choose another --run-dir",
                            self.run_dir)
        loop = self._setup(stop_after)  # before the run folder is made: a bad table or split leaves nothing
        if ck is not None and ck.step > loop.total:  # the one-cycle schedule cannot be wound back past its end
            raise UserError(f"--resume: the run has trained {ck.step} steps, more than the {loop.total} this run "
                            f"has ({self.cfg.optim.epochs} epoch(s) of {loop.steps_per_epoch}, optim.max_steps = "
                            f"{self.cfg.optim.max_steps}); resume with optim.max_steps of at least {ck.step}"
                            + (" (or 0) and more optim.epochs"
                               if self.cfg.optim.epochs * loop.steps_per_epoch < ck.step else ""),
                            self.folder.last)
        if ck is None:  # a new run's folder and config.toml wait for its first batch (_open_run_folder)
            self._folder_ready = False
        else:
            self._tidy_run_dir()
            self._resume(loop, ck)
        self._arm(loop)
        if self.on_start is not None and self.dist.is_main:
            self.on_start()
        try:
            while loop.epoch < self.cfg.optim.epochs and loop.running:
                if not self._epoch(loop):
                    break
            if not loop.stopped:
                if loop.last_val is None or loop.last_val.get("step") != loop.step:
                    loop.last_val = self._validate(loop.depth_m, loop.step, loop.epoch, final=True) or loop.last_val
                self._save(self._checkpoint(loop), LAST)
        finally:
            loop.loader.close()
            if getattr(self, "_runlog", None) is not None:
                self._runlog.close()
                self._runlog = None
            ddp.barrier(self.dist)
        return {
            "run_dir": str(self.run_dir),
            "steps": loop.step,
            "total_steps": loop.total,
            "epochs_done": loop.epoch,
            "output": self.output,
            "size": list(self.size),
            "scale_ambiguous": self.scale_ambiguous,
            **loop.counters,
            "validation": loop.last_val,
            "checkpoint": str(self.folder.last),
            "stopped_early": loop.stopped,
            "deadline_reached": loop.timed_out,
        }

    def _tidy_run_dir(self) -> None:
        """Create the run folder; remove the temporaries of writes a kill cut short (the real files are
        whole): ours, the old mkstemp ones, and ``.NAME.tmp-PID-*`` of dead processes."""
        if not self.dist.is_main:
            return
        self.run_dir.mkdir(parents=True, exist_ok=True)
        for stale in self.ckpt_dir.glob(".*.pt") if self.ckpt_dir.is_dir() else ():
            stale.unlink(missing_ok=True)
        for folder in (self.run_dir, self.folder.samples):
            remove_stale_in(folder)

    def _setup(self, stop_after: int | None) -> LoopState:
        """Tables, networks, optimiser, loader and schedule: the loop at step 0 (UserError when the
        split is too small for a batch or the schedule too short)."""
        cfg, d = self.cfg, self.dist
        geom = self._geometry()
        depth, pose = self._models()
        self.depth, self.pose = depth, pose  # the trained networks, for callers (and the DDP test)
        params = list(depth.parameters()) + list(pose.parameters())
        o = cfg.optim
        opt = ranger(params, o.lr, o.weight_decay, o.lookahead_k, o.lookahead_alpha, o.beta1, o.eps,
                     o.grad_centralization)
        bs = cfg.optim.batch_size
        # batches in DataLoader workers: DistributedSampler's order, a seed per sample (train/loader.py)
        workers = resolve_workers(cfg.data.workers, cached=isinstance(self.data.train, CachedDataset))
        from .camera_sampler import draw_weights

        self.sampler_weights = draw_weights(cfg.data.sampler, self.data.sampler, self.data.train)
        loader = TrainLoader(self.data.train, bs, cfg.run.seed, d.rank, d.world_size, workers,
                             pin_memory=self.device.type == "cuda", weights=self.sampler_weights)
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
        if self.deadline is None:
            sched = one_cycle(
                opt, cfg.optim.lr, total, cfg.optim.pct_start, cfg.optim.div_factor, cfg.optim.final_div_factor
            )
        else:  # the same curve on the time left to the deadline (ends annealed at the step cap if that comes first)
            sched = TimedOneCycle(opt, cfg.optim.lr, total, self.deadline, self.clock, cfg.optim.pct_start,
                                  cfg.optim.div_factor, cfg.optim.final_div_factor)
        return LoopState(depth=depth, pose=pose, params=params, opt=opt, sched=sched, loader=loader, geom=geom,
                         steps_per_epoch=steps_per_epoch, total=total,
                         counters=StepCounters(self.device),  # on the device: read when logged or saved
                         stop_after=stop_after)

    def _open_run_folder(self) -> None:
        """Make a new run's folder and write its ``config.toml``, once: when the first batch was read (its
        images decoded) or before anything else is written, so that a split whose images are truncated,
        or not the calibration's size, exits 2 with nothing written."""
        if getattr(self, "_folder_ready", True):
            return
        self._folder_ready = True
        self._tidy_run_dir()
        self._write_config()

    def _write_config(self) -> None:
        """``config.toml``: the config and what the trainer resolved (written once every check passed)."""
        if self.dist.is_main:
            write_text_atomic(self.folder.config, self.cfg.to_toml(self.resolved()))

    def _resume(self, loop: LoopState, ck: Checkpoint) -> None:
        """Continue ``loop`` from ``ck``: weights, optimiser, schedule, RNG, position and counters
        (the last checks; then the run folder is written), metrics.jsonl cut back to the checkpoint,
        a note when the schedule's length changed, and the epoch checkpoint a kill cut short."""
        restore(ck, loop)
        loop.step, loop.epoch, loop.batch = ck.step, ck.epoch, ck.batch_in_epoch
        loop.counters.update(ck.counters)
        loop.resumed = True
        self._write_config()
        self._truncate_metrics(loop.step)
        old_total = ck.scheduler.get("total_steps")
        if old_total != loop.sched.total_steps:
            self._log({"step": loop.step, "note": f"schedule length changed from {old_total} to {loop.total} steps"})
        if loop.batch == 0 and loop.epoch > 0 and not self.folder.epoch(loop.epoch).is_file():
            # the end-of-epoch checkpoint's write was cut short by a kill: write it again
            self._save_epoch(self._checkpoint(loop), loop.epoch)

    def _arm(self, loop: LoopState) -> None:
        """Ready ``loop`` for its first step: device-side optimiser counts, the DDP-wrapped networks in
        train mode, the objective's settings, autocast, the logging clocks."""
        make_capturable(loop.opt, self.device)  # RAdam's step counts on the GPU: the guarded step needs no host read
        loop.depth_m, loop.pose_m = ddp.wrap(loop.depth, self.dist, self.device), ddp.wrap(loop.pose, self.dist,
                                                                                           self.device)
        loop.depth_m.train()
        loop.pose_m.train()
        loop.settings = ObjectiveSettings.from_config(self.cfg, self.output, scale_aware=not self.scale_ambiguous,
                                                      resolution=self.loss_resolution)
        loop.autocast = (lambda: torch.autocast("cuda", dtype=torch.bfloat16)) if self.use_amp else None
        loop.t_log, loop.n_log, loop.wait = time.perf_counter(), 0, 0.0

    def _epoch(self, loop: LoopState) -> bool:
        """Train from ``loop.batch`` to the end of ``loop.epoch``, writing ``last.pt`` every
        ``run.checkpoint_every`` steps; then validate and write the epoch checkpoint. Returns False when
        the run ended inside the epoch (stopped, out of steps or past the deadline)."""
        cfg = self.cfg
        batches = loop.loader.epoch(loop.epoch, loop.batch)
        while loop.batch < loop.steps_per_epoch and loop.running:
            self._train_step(loop, self._next_batch(loop, batches))
            loop.step += 1
            loop.batch += 1
            if not loop.resumed and loop.step == min(loop.total, LEARN_CHECK_STEPS):
                self._check_learning(loop.counters, loop.step)
            loop.stopped = loop.stop_after is not None and loop.step >= loop.stop_after
            loop.timed_out = self._past_deadline()
            if loop.step % cfg.run.checkpoint_every == 0 or loop.stopped:
                self._save(self._checkpoint(loop), LAST)
        if loop.batch < loop.steps_per_epoch:
            return False  # stopped or out of steps mid-epoch
        # end of epoch: validation and the per-epoch checkpoint
        loop.last_val = self._validate(loop.depth_m, loop.step, loop.epoch) or loop.last_val
        loop.epoch += 1
        loop.batch = 0
        ck = self._checkpoint(loop)
        self._save(ck, LAST)
        self._save_epoch(ck, loop.epoch)
        return True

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
        """``last.pt`` checked against this run (``checkpointing.checked_resume``)."""
        return checked_resume(last, self.cfg, self.camera, self.size)

    def _past_deadline(self) -> bool:
        """Whether the next step would end past ``deadline``, judged by the last step's time on ``clock``
        (on any rank, so that all ranks stop at the same step): a run stops before a step that would
        overrun rather than after it (on a busy machine one step can take many seconds)."""
        if self.deadline is None:
            return False
        now = self.clock()
        last = getattr(self, "_deadline_tick", None)
        self._deadline_tick = now
        step = now - last if last is not None else 0.0
        return ddp.any_flag(now + step >= self.deadline, self.dist, self.device)

    def _next_batch(self, loop: LoopState, it) -> dict:
        """The next batch of the epoch's iterator; the time spent waiting for it is counted."""
        t = time.perf_counter()
        batch = next(it)
        loop.wait += time.perf_counter() - t
        self._open_run_folder()
        return batch

    def _train_step(self, loop: LoopState, batch: dict) -> None:
        """Step ``loop.step`` (0-based; ``loop.step`` + 1 steps are done after it) on ``batch``: the
        objective, backward, the guarded optimiser step, the schedule, then logging, callbacks and the
        sample image (the caller advances ``loop.step``)."""
        cfg, d = self.cfg, self.dist
        seed_everything(step_seed(cfg.run.seed, loop.step, d.rank))
        geoms = self.bank.for_batch(batch.get("calib"))  # each sample its own calibration (read on the CPU)
        batch = {k: (v.to(self.device, non_blocking=True) if torch.is_tensor(v) else v) for k, v in batch.items()}
        if getattr(self, "camera_bank", None) is not None and self.camera_bank.per_sample:  # each sample its maps
            batch["camera_maps"] = self.camera_bank.for_batch(batch["calib"])
        loop.opt.zero_grad()
        # no host synchronisation from here to the logging below (tests/train/test_no_sync.py)
        res = compute_tensors(batch, loop.depth_m, loop.pose_m, geoms[0], loop.settings, loop.autocast, geoms)
        res["loss"].backward()
        # a step with nothing to learn or a non-finite gradient is skipped on the device (train/step.py)
        ok = all_ranks(~res["empty"] & grads_finite(loop.params), d)
        if cfg.optim.grad_clip:
            torch.nn.utils.clip_grad_norm_(loop.params, cfg.optim.grad_clip)
        apply_step(loop.opt, ok)
        loop.counters.add(ok, res["empty"])
        lr = loop.sched.get_last_lr()[0]
        self._advance_schedule(loop)
        done = loop.step + 1
        loop.n_log += cfg.optim.batch_size * d.world_size
        rec = None
        if done % cfg.run.log_every == 0 or done == loop.sched.total_steps:
            dt = time.perf_counter() - loop.t_log
            rec = {
                "step": done,
                "epoch": loop.epoch,
                "lr": lr,
                **{k: float(v) for k, v in res["terms"].items()},
                "img_per_s": loop.n_log / max(dt, 1e-9),
                "data_wait": loop.wait / max(dt, 1e-9),  # share of the wall time spent waiting for batches
                **loop.counters,
            }
            self._log(rec)
            loop.t_log, loop.n_log, loop.wait = time.perf_counter(), 0, 0.0
        if self.on_step is not None and d.is_main:
            self.on_step(done, loop.sched.total_steps)
        if rec is not None and self.on_log is not None and d.is_main:
            self.on_log(rec)
        if d.is_main and (done % cfg.run.sample_every == 0 or done == 1):
            self._sample(batch, res, done)

    def _advance_schedule(self, loop: LoopState) -> None:
        """The learning-rate schedule one step on (after the optimiser step, skipped or not)."""
        with warnings.catch_warnings():  # a skipped first step is deliberate: keep the schedule on the step count
            warnings.filterwarnings("ignore", message="Detected call of `lr_scheduler.step", category=UserWarning)
            loop.sched.step()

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
                # each image its own calibration's maps (data.calib, given, is every image's camera)
                **({"camera": self.camera_bank.for_item(None if cfg.data.calib else self.data.val)}
                   if getattr(self, "camera_bank", None) is not None else {}),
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
                self.folder.sample(step),
                batch["color"][0, 1],
                res["depth"][0],
                res["recon"][0],
                res["mask"][0].float(),
                f"step {step}",
            )
            self._logger().images(step, batch["color"][0, 1], res["depth"][0], res["recon"][0])
        except (OSError, ValueError) as e:  # a sample is never worth stopping a run
            self._log({"step": step, "warning": f"sample not written: {e}"})
