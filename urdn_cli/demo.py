"""``urdn demo``: the whole pipeline on built-in synthetic data, in one command.

For each camera (KITTI-like raw brown_conrady, WoodScape-like 190° polynomial fisheye): synthesise a
small dataset, bake its ray LUT, train the ``tiny`` preset within a time budget, evaluate on the
held-out sequence against its LiDAR, predict a few frames, and write ``DIR/report.md`` with the
metrics table and PNGs. Every step is a library call; this module only sequences them.
"""

from __future__ import annotations

import json
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from .errors import UserError
from .inputs import load_array
from .train.run_folder import RunFolder

MAX_MINUTES = 7 * 24 * 60.0  # a week: the longest budget --minutes takes
#: preset -> (label, render size, training size)
CAMERAS: dict[str, tuple[str, tuple[int, int], tuple[int, int]]] = {
    "kitti": ("KITTI-like raw frames (brown_conrady, barrel distortion)", (384, 128), (192, 64)),
    "woodscape_fv": ("WoodScape-like 190° fisheye (polynomial)", (256, 192), (128, 96)),
}


#: the demo's short-budget schedule on top of the ``tiny`` preset: twice the optimiser steps in the same
#: time, with a higher peak (the runs that chose it: docs/tuning.md, "The demo's short-budget schedule")
SHORT_BUDGET = ("optim.batch_size=2", "optim.lr=2e-3")

#: the most of a camera's budget that rendering its dataset may take (fewer frames per sequence when the
#: measured render speed says the default would not fit)
SYNTH_SHARE = 0.3

#: the training run's caps, far beyond what a demo budget trains: the deadline ends the run, and the
#: one-cycle learning rate follows the time left to it (``train.optim.TimedOneCycle``)
STEP_CAP, EPOCH_CAP = 1_000_000, 100_000

#: the first training steps whose CPU share says whether the machine is busy (steps 1 and 2 pay for
#: allocation, the LUT and the first sample PNG: the share is taken over steps 2 .. BUSY_STEPS)
BUSY_STEPS = 8

#: LiDAR azimuth step of the demo's datasets (degrees)
LIDAR_STEP = 0.18

#: seconds the parent keeps for itself after the cameras' deadline (collecting the workers, the report)
REPORT_RESERVE = 3.0


def eval_reserve(seconds: float) -> float:
    """Seconds a camera keeps after training for evaluation, the prediction panel and the plots."""
    return 12.0 + 0.05 * seconds


@dataclass
class DemoResult:
    """What one camera's run produced. ``spent``: seconds per phase (synthesis, training, evaluation);
    ``frames``: frames per sequence of its data; ``reused``: the data was already there."""

    preset: str
    data: Path
    run_dir: Path
    checkpoint: Path
    lut: Path
    report: dict
    steps: int
    train_seconds: float
    images_per_second: float
    best_constant_abs_rel: float | None
    pngs: dict[str, Path] = field(default_factory=dict)
    spent: dict[str, float] = field(default_factory=dict)
    frames: int = 0
    reused: bool = False
    deadline_reached: bool = False
    notes: list[str] = field(default_factory=list)
    disk: dict[str, int] = field(default_factory=dict)  # bytes kept per part (data, luts, run, pictures)


def disk_use(path: Path) -> int:
    """Bytes of the files under ``path`` (a file hard-linked twice counts once; links are not followed)."""
    seen, total = set(), 0
    for p in Path(path).rglob("*"):
        try:
            st = p.lstat()
        except OSError:
            continue
        if p.is_file() and not p.is_symlink() and (st.st_dev, st.st_ino) not in seen:
            seen.add((st.st_dev, st.st_ino))
            total += st.st_size
    return total


def keep_what_a_user_needs(run_dir: Path) -> Path:
    """Remove a finished demo run's resumable checkpoints (``last.pt``: weights, optimiser state and pose
    network, ~480 MB at ``tiny``; the per-epoch ones) and keep ``model.pt`` (the depth weights, camera, size
    and config that ``urdn predict``, ``urdn eval`` and ``urdn export`` take), ``metrics.jsonl`` and
    ``config.toml``. Returns ``model.pt``'s path. A demo run is never resumed: it trains to its deadline."""
    run = RunFolder(run_dir)
    for p in run.checkpoints.glob("*.pt"):
        if p != run.model:
            p.unlink()
    return run.model


#: ``progress(label, done, total)``: one bar per label ("kitti: synthesise", "kitti: train", ...)
ProgressFn = Callable[[str, int, int], None]


def _say(log: Callable[[str], None] | None, msg: str) -> None:
    if log is not None:
        log(msg)


def data_options(preset: str, size: tuple[int, int], sequences: int, seed: int) -> dict:
    """What a demo dataset's manifest records (besides its frames per sequence)."""
    return {"preset": preset, "size": [int(size[0]), int(size[1])], "sequences": int(sequences), "seed": int(seed),
            "lidar_azimuth_step": LIDAR_STEP}


def reusable(found: dict | None, want: dict, least: int, most: int) -> bool:
    """Whether a dataset whose manifest options are ``found`` serves a run that wants ``want`` with
    ``least`` .. ``most`` frames per sequence (the same options, frames within the range)."""
    if found is None:
        return False
    frames = found.get("frames")
    rest = {k: v for k, v in found.items() if k != "frames"}
    return rest == want and isinstance(frames, int) and least <= frames <= most


def synth_dataset(out: Path, preset: str, size: tuple[int, int], sequences: int, frames: int, seed: int,
                  progress: Callable[[int, int], None] | None = None) -> Path:
    """Render the dataset, unless ``out`` already holds this one (its manifest says so and its files are
    all there). Returns ``out``."""
    from .data.synthetic import manifest
    from .data.synthetic.writer import SynthOptions, synthesize

    want = data_options(preset, size, sequences, seed)
    m = manifest.read(out)
    if m is not None and reusable(m["options"], want, frames, frames) and manifest.problem(out, m) is None:
        return out
    synthesize(SynthOptions(out=out, camera=preset, size=size, sequences=sequences, frames=frames, seed=seed,
                            lidar_azimuth_step=LIDAR_STEP, overwrite=True), progress=progress)
    manifest.write(out, {**want, "frames": frames})
    return out


@dataclass
class RenderProbe:
    """Seconds per camera render and per LiDAR sweep at the demo's size, and the share of a core it got."""

    per_render: float
    per_sweep: float
    share: float
    seconds: float = 0.0  # what the probe itself took


def probe_render(preset: str, size: tuple[int, int], seed: int, clock=time.monotonic) -> RenderProbe:
    """Time one render and one LiDAR sweep of a demo street (after a warm-up render)."""
    import torch

    from .budget import cpu_share
    from .data.synthetic import lidar, trajectory, world
    from .data.synthetic import presets as P
    from .data.synthetic.render import CameraRenderer

    start = clock()
    rig = P.kitti_rigs()[0] if preset == "kitti" else P.woodscape_rig()
    r = CameraRenderer(rig.camera.scaled(*size), rig.T_vehicle_from_cam)
    traj, w = trajectory.make(seed * 1000), world.generate(seed * 1000, -90.0, 200.0)
    pose = traj.T_world_from_vehicle(1.0)
    r.render(w, 1.0, pose)
    t0, c0 = clock(), time.process_time()
    r.render(w, 1.0, pose)
    t1 = clock()
    lidar.scan(w, 1.0, pose @ rig.T_vehicle_from_lidar, LIDAR_STEP)
    t2, c2 = clock(), time.process_time()
    threads = torch.get_num_threads()
    return RenderProbe(t1 - t0, t2 - t1, cpu_share(c2 - c0, t2 - t0, threads), clock() - start)


def demo_data(out: Path, preset: str, size: tuple[int, int], sequences: int, frames: int, seed: int,
              seconds: float, log=None, progress: Callable[[int, int], None] | None = None,
              clock=time.monotonic) -> tuple[int, bool, RenderProbe]:
    """The camera's dataset within ``seconds``: reused when ``out`` holds one rendered with the same options
    and about as many frames as fit now (checked against its manifest), else rendered with the frames per
    sequence (up to ``frames``) that the measured render speed fits. Returns (frames, reused, probe)."""
    from .budget import frames_for_budget
    from .data.synthetic import manifest
    from .data.synthetic.writer import SynthOptions, synthesize

    probe = probe_render(preset, size, seed, clock)
    layout = "woodscape" if preset == "woodscape_fv" else "kitti"
    n = frames_for_budget(seconds, probe.per_render, probe.per_sweep, layout, sequences, frames, least=min(6, frames))
    want = data_options(preset, size, sequences, seed)
    m = manifest.read(out)
    if m is not None and reusable(m["options"], want, min(n, -(-3 * n // 4)), frames):
        why = manifest.problem(out, m)
        if why is None:
            return int(m["options"]["frames"]), True, probe
        _say(log, f"[{preset}] not reusing {out}: {why}")
    _say(log, f"[{preset}] synthesising {sequences}×{n} frames at {size[0]}x{size[1]} → {out}"
              + (f" ({frames} asked; {n} fit in {seconds:.0f} s at the measured {probe.per_render:.2f} s per render)"
                 if n < frames else ""))

    def render(k: int, on: Callable[[int, int], None] | None) -> None:
        synthesize(SynthOptions(out=out, camera=preset, size=size, sequences=sequences, frames=k, seed=seed,
                                lidar_azimuth_step=LIDAR_STEP, overwrite=True), progress=on)

    t0 = clock()
    try:
        render(n, pace_guard(progress, clock, layout, n, probe))
    except RenderingSlow as slow:  # resize to the pace seen (the partial dataset is gone) and render once more
        left = seconds - (clock() - t0) - probe.seconds
        n = frames_for_budget(left, slow.factor * probe.per_render, slow.factor * probe.per_sweep, layout,
                              sequences, n, least=min(3, n))
        probe.share = min(probe.share, 1.0 / slow.factor)
        _say(log, f"[{preset}] rendering ran {slow.factor:.1f}× slower than the probe: synthesising "
                  f"{sequences}×{n} frames instead")
        render(n, progress)
    manifest.write(out, {**want, "frames": n})
    return n, False, probe


class RenderingSlow(Exception):
    """Raised from synthesis' progress callback when its first frames ran ``factor`` × slower than sized."""

    def __init__(self, factor: float):
        super().__init__(f"rendering {factor:.1f}x slower than the probe")
        self.factor = factor


#: synthesis restarts with fewer frames when its first frames ran this much slower than the probe said
SLOW_RESTART = 1.5


def pace_guard(progress: Callable[[int, int], None] | None, clock, layout: str, frames: int, probe: RenderProbe
               ) -> Callable[[int, int], None]:
    """``progress`` with a check: once a quarter of the first sequence's frames have rendered (at least 2,
    and before any KITTI sweep), raise ``RenderingSlow`` if the renders after the first took more than
    ``SLOW_RESTART`` × what the probe predicts for them (``budget.probe_seconds``): on a machine that got
    busier the demo then renders fewer frames rather than overrun its synthesis share. The clock starts
    at the first render's end, so the dataset's set-up (cameras, world, the first render's one-time
    costs) is not taken for slow rendering."""
    from .budget import probe_seconds, slowdown

    t0 = None
    at = min(frames, max(2, frames // 4))

    def on(done: int, total: int) -> None:
        nonlocal t0
        if progress is not None:
            progress(done, total)
        if done == 1:
            t0 = clock()
        elif done == at and t0 is not None:
            expected = (probe_seconds(layout, done, probe.per_render, probe.per_sweep)
                        - probe_seconds(layout, 1, probe.per_render, probe.per_sweep))
            factor = slowdown(clock() - t0, expected)
            if factor > SLOW_RESTART:
                raise RenderingSlow(factor)
    return on


def train_config(data: Path, size: tuple[int, int], max_steps: int, seed: int, extra: Sequence[str] = ()):
    """The tiny preset on ``data`` at ``size`` for ``max_steps`` steps."""
    from .train.config import build

    sets = [f"data.size={size[0]}x{size[1]}", f"optim.max_steps={max_steps}", f"run.seed={seed}",
            "run.sample_every=100000", *extra]
    return build("tiny", {}, None, sets, {"data": {"root": str(data)}})


def expected_steps(done: int, elapsed: float, span: float) -> int:
    """The steps a run to a deadline will have done, judged after ``done`` steps in ``elapsed`` of its
    ``span`` seconds (for the progress bar; always more than ``done`` while it runs)."""
    if elapsed <= 0 or span <= 0:
        return done + 1
    return max(done + 1, round(done * span / elapsed))


def run_camera(root: Path, preset: str, deadline: float, seed: int = 0, sequences: int = 5, frames: int = 30,
               log: Callable[[str], None] | None = None, progress: ProgressFn | None = None,
               clock=time.monotonic) -> DemoResult:
    """Synthesise (or reuse), bake, train, evaluate and predict for one camera preset under ``root/preset``,
    done by ``deadline`` (a time on ``clock``): rendering takes at most ``SYNTH_SHARE`` of the time, training
    stops at the deadline less ``eval_reserve``, whatever its steps cost."""
    import shutil

    import torch

    from .budget import Budget, busy_factor, cpu_share, is_busy
    from .evaluate.pipeline import evaluate
    from .evaluate.report import write_plot
    from .lut import get_or_bake
    from .train.trainer import Trainer
    from .train.training_data import open_training_data

    _, render_size, train_size = CAMERAS[preset]
    budget = Budget(deadline, clock)
    total = budget.left()
    base = root / preset
    data = base / "data"
    notes: list[str] = []
    with budget.phase("synthesis"):
        n, reused, rprobe = demo_data(data, preset, render_size, sequences, frames, seed, SYNTH_SHARE * total, log,
                                      _bar(progress, f"{preset}: synthesise"), clock)
    if reused:
        _say(log, f"[{preset}] reusing {sequences}×{n} frames at {render_size[0]}x{render_size[1]} in {data} "
                  "(same seed and sizes; checked against its manifest)")
    if is_busy(rprobe.share):
        notes.append(f"busy machine: the render probe got {rprobe.share:.0%} of the core(s) it ran on")
        _say(log, f"[{preset}] {notes[-1]}: sizing to the measured speed; training stops at the deadline")

    # on a busy machine evaluation is slower too: its reserve grows with how little of a core the probe got
    train_deadline = deadline - eval_reserve(total) * busy_factor(rprobe.share)
    # no validation split pass: the demo evaluates on the test sequence right after (and the final
    # validation would run past the training deadline)
    extra = [*SHORT_BUDGET, f"data.luts={base / 'luts'}", f"optim.epochs={EPOCH_CAP}", "run.validate=false",
             "run.log_every=1"]  # every step on the training curve (a demo run has tens to hundreds)
    cfg = train_config(data, train_size, STEP_CAP, seed, extra)
    td = open_training_data(cfg)
    lut = get_or_bake(td.camera, train_size, scales=4, folder=base / "luts")
    lut_path = Path(lut.path) if getattr(lut, "path", None) else base / "luts"
    _say(log, f"[{preset}] training tiny ({', '.join(SHORT_BUDGET)}) at {train_size[0]}x{train_size[1]} until "
              f"{max(0.0, train_deadline - clock()):.0f} s from now (the learning rate follows the time left)")
    run_dir = base / "run"
    shutil.rmtree(run_dir, ignore_errors=True)  # a fresh run for this budget
    bar = _bar(progress, f"{preset}: train")
    stamps: list[tuple[float, float]] = []
    t0 = clock()

    def timed(done: int, total: int) -> None:
        stamps.append((clock(), time.process_time()))
        if bar is not None:
            bar(done, expected_steps(done, stamps[-1][0] - t0, train_deadline - t0))

    with budget.phase("training"):
        # one run to the deadline: whatever its steps cost, it trains until then and has annealed by then
        summary = Trainer(cfg, run_dir, td, resume=False, on_step=timed, deadline=train_deadline,
                          clock=clock).run()
        train_seconds = clock() - t0
    if len(stamps) > 2:
        last = stamps[min(len(stamps), BUSY_STEPS) - 1]
        share = cpu_share(last[1] - stamps[1][1], last[0] - stamps[1][0], torch.get_num_threads())
        if is_busy(share):
            notes.append(f"busy machine: the first training steps got {share:.0%} of the core(s) they ran on")
    if bar is not None and summary["steps"]:
        bar(int(summary["steps"]), int(summary["steps"]))  # the bar ends full when the deadline ended the run
    ckpt = Path(summary["checkpoint"])

    _say(log, f"[{preset}] evaluating on the held-out sequence against LiDAR")
    with budget.phase("evaluation"):
        res = evaluate(data, split="eigen", checkpoint=ckpt, gt="velodyne", camera="raw", details=True)
        pngs = {"errors": write_plot(res, base / "eval.png")}
        pngs["curve"] = plot_training_curve(RunFolder(run_dir).metrics, base / "training_curve.png")
        pngs["predictions"] = predict_panel(ckpt, data, base / "predictions.png")
    ckpt = keep_what_a_user_needs(run_dir)
    disk = {"data": disk_use(data), "luts": disk_use(base / "luts"), "run": disk_use(run_dir),
            "pictures": sum(p.stat().st_size for p in pngs.values())}
    best_const = (res.report.get("best_constant") or {}).get("abs_rel")  # same images, GT and protocol
    return DemoResult(preset=preset, data=data, run_dir=run_dir, checkpoint=ckpt, lut=lut_path, report=res.report,
                      steps=int(summary["steps"]), train_seconds=train_seconds,
                      images_per_second=cfg.optim.batch_size * summary["steps"] / max(train_seconds, 1e-9),
                      best_constant_abs_rel=best_const, pngs=pngs, spent=dict(budget.spent), frames=n,
                      reused=reused, deadline_reached=bool(summary.get("deadline_reached")), notes=notes, disk=disk)


def _bar(progress: ProgressFn | None, label: str) -> Callable[[int, int], None] | None:
    """``progress`` bound to one label, as the ``(done, total)`` callback that synthesis and training take."""
    if progress is None:
        return None
    return lambda done, total: progress(label, done, total)


def plot_training_curve(metrics: Path, out: Path) -> Path:
    """PNG of the training loss (and validation abs rel where present) against the step."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    text = metrics.read_text() if metrics.is_file() else ""  # a run stopped before its first log line has none
    rows = [json.loads(line) for line in text.splitlines() if line.strip()]
    tr = [(r["step"], r["loss"]) for r in rows if "loss" in r and r.get("kind", "train") == "train"]
    va = [(r["step"], r["abs_rel"]) for r in rows if "abs_rel" in r]
    if not va:
        va = [(r["step"], r["metrics"]["abs_rel"]) for r in rows if isinstance(r.get("metrics"), dict)]
    fig, ax = plt.subplots(figsize=(7, 3.6))
    if tr:
        s, v = zip(*tr, strict=True)
        ax.plot(s, v, lw=1, label="training loss")
    ax.set_xlabel("step")
    ax.set_ylabel("loss")
    ax.grid(alpha=0.3)
    if va:
        ax2 = ax.twinx()
        s, v = zip(*va, strict=True)
        ax2.plot(s, v, "o-", color="tab:red", label="validation abs rel")
        ax2.set_ylabel("validation abs rel", color="tab:red")
    ax.set_title("training curve")
    fig.tight_layout()
    fig.savefig(out, dpi=110)
    plt.close(fig)
    return out


def predict_panel(checkpoint: Path, data: Path, out: Path, n: int = 3) -> Path:
    """PNG: a few held-out raw frames beside their predicted depth and the dense ground truth."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import torch

    from . import data as D
    from .evaluate.pipeline import images_to_batch, read_image
    from .nets import load_predictor

    pred = load_predictor(checkpoint)
    lines = D.read_split(D.split_path(data, "eigen", "test"))
    pick = [lines[i] for i in np.linspace(0, len(lines) - 1, n).round().astype(int)]
    h_over_w = pred.size[1] / pred.size[0]
    fig, axes = plt.subplots(n, 3, figsize=(12, n * (4.0 * h_over_w + 0.5)))
    for row, line in zip(np.atleast_2d(axes), pick, strict=True):
        fp = D.frame_paths(data, line, raw=True)
        img = read_image(fp.image)
        with torch.no_grad():
            d = pred(images_to_batch([img], pred.size))[0, 0].cpu().numpy()
        gt_path = fp.dense_distance if pred.output == "distance" else fp.dense_depth
        gt = load_array(gt_path, "dense ground truth") if gt_path is not None and Path(gt_path).exists() else None
        # inverse depth, as Monodepth2 shows it: near is bright; the ground truth is 0 (white) on the sky
        inv = 1.0 / np.maximum(d, 1e-3)
        ref = 1.0 / gt[gt > 0] if gt is not None and (gt > 0).any() else inv
        vmax = float(np.percentile(ref, 99))
        row[0].imshow(img)
        row[0].set_title("raw input")
        row[1].imshow(inv, cmap="magma", vmin=0, vmax=vmax)
        row[1].set_title(f"predicted 1/{pred.output}")
        if gt is not None:
            row[2].imshow(np.where(gt > 0, 1.0 / np.maximum(gt, 1e-3), np.nan), cmap="magma", vmin=0, vmax=vmax)
            row[2].set_title(f"ground-truth 1/{pred.output} (white: sky)")
        for a in row:
            a.axis("off")
    fig.tight_layout()
    fig.savefig(out, dpi=100)
    plt.close(fig)
    return out


METRICS = ("abs_rel", "sq_rel", "rmse", "rmse_log", "a1", "a2", "a3")


def write_report(root: Path, results: list[DemoResult], minutes: float, wall_seconds: float | None = None) -> Path:
    """``root/report.md``: the metrics table (a row of the paper's Table 1 per camera), how the budget was
    spent, and the PNGs. ``wall_seconds``: how long the whole demo took, where known."""
    from .fsutil import write_text_atomic

    lines = ["# urdn demo report", "",
             f"Synthetic data, `tiny` preset, a budget of {minutes:g} minutes"
             + (f" (this run took {wall_seconds / 60:.1f} minutes of wall time)" if wall_seconds else "")
             + ". Metrics on the "
             "held-out sequence against its simulated 64-beam LiDAR, projected through the raw lens model, "
             "**without median scaling** (the pose translation is scaled by odometry).", "",
             "| camera | model | GT | images | abs_rel | sq_rel | rmse | rmse_log | a1 | a2 | a3 "
             "| best constant abs_rel |",
             "| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |"]
    for r in results:
        m = r.report["metrics"]
        const = "" if r.best_constant_abs_rel is None else f"{r.best_constant_abs_rel:.3f}"
        model = r.report["evaluated"].get("camera_model", "")
        gt = f"{r.report['ground_truth']['source']} ({r.report['ground_truth']['value']})"
        cells = [CAMERAS[r.preset][0], model, gt, str(r.report["n_images"]), *(f"{m[k]:.3f}" for k in METRICS), const]
        lines.append("| " + " | ".join(cells) + " |")
    lines += ["", "The best constant is the single depth (distance for the fisheye) that minimises abs_rel on the "
              "same test images and LiDAR points under the same protocol: the floor a model that learned geometry "
              "beats by a wide margin.", ""]
    for r in results:
        m, c = r.report["metrics"]["abs_rel"], r.best_constant_abs_rel
        if c is not None:
            lines.append(f"- {CAMERAS[r.preset][0]}: " + (
                f"abs_rel {m:.3f} against {c:.3f} for the best constant: it has learned geometry." if m < 0.8 * c
                else f"abs_rel {m:.3f} against {c:.3f} for the best constant: not beaten clearly within "
                     f"{r.steps} steps. Give it more time (`urdn demo --minutes 30`)."))
    lines += ["", *time_section(results, minutes, wall_seconds), "", *disk_section(results), ""]
    for r in results:
        lines += [f"## {CAMERAS[r.preset][0]}", "",
                  f"- data: `{r.data}`; LUT: `{r.lut}`; checkpoint: `{r.checkpoint}`",
                  f"- {r.steps} training steps in {r.train_seconds:.0f} s ({r.images_per_second:.1f} images/s)",
                  "", f"![training curve]({r.pngs['curve'].relative_to(root)})", "",
                  f"![predictions]({r.pngs['predictions'].relative_to(root)})", "",
                  f"![errors]({r.pngs['errors'].relative_to(root)})", ""]
    return write_text_atomic(root / "report.md", "\n".join(lines) + "\n")


def disk_section(results: list[DemoResult]) -> list[str]:
    """The report's "Disk" lines: what each camera keeps, in MB (the run keeps ``model.pt``, not the
    resumable ``last.pt``: ``keep_what_a_user_needs``)."""
    if not any(r.disk for r in results):
        return []
    mb = 1e6

    def size(n: float) -> str:
        return f"{n / mb:.1f} MB" if n < 10 * mb else f"{n / mb:.0f} MB"

    lines = ["## Disk", "", "| camera | data | ray tables | run (model.pt, metrics, config) | pictures | total |",
             "| --- | --- | --- | --- | --- | --- |"]
    for r in results:
        d = r.disk
        lines.append(f"| {CAMERAS[r.preset][0]} | " + " | ".join(size(d.get(k, 0)) for k in
                                                               ("data", "luts", "run", "pictures"))
                     + f" | {size(sum(d.values()))} |")
    total = sum(sum(r.disk.values()) for r in results)
    lines += ["", f"The demo keeps {size(total)}. Each run keeps `checkpoints/model.pt` (what `urdn predict`, "
              "`urdn eval` and `urdn export` take); the resumable `last.pt` (weights, optimiser state and the "
              "pose network) is removed once the camera is evaluated, as a demo run is never resumed."]
    return lines


PHASES = ("synthesis", "training", "evaluation")


def time_section(results: list[DemoResult], minutes: float, wall_seconds: float | None) -> list[str]:
    """The report's "Time" section: budget, wall time, and each camera's seconds per phase."""
    out = ["## Time", ""]
    budget = 60.0 * minutes
    if wall_seconds:
        out.append(f"Budget {budget:.0f} s, wall time {wall_seconds:.0f} s "
                   f"({100 * (wall_seconds / budget - 1):+.0f} % of the budget)"
                   + (" with the cameras side by side." if len(results) > 1 and _side_by_side(results, wall_seconds)
                      else "."))
        out.append("")
    out += ["| camera | frames/sequence | " + " | ".join(f"{p} (s)" for p in PHASES) + " | steps | stopped by |",
            "| --- | --- | " + " | ".join("---" for _ in PHASES) + " | --- | --- |"]
    for r in results:
        data = f"{r.frames} (reused)" if r.reused else str(r.frames)
        cells = [r.preset, data, *(f"{r.spent.get(p, 0.0):.0f}" for p in PHASES), str(r.steps),
                 "the deadline" if r.deadline_reached else "the end of its schedule"]
        out.append("| " + " | ".join(cells) + " |")
    notes = [f"- {r.preset}: {n}" for r in results for n in r.notes]
    if notes:
        out += ["", "The machine was busy with other work; the demo sized its data and its training schedule to "
                    "the speed it measured and stopped training at the deadline:", *notes]
    return out


def _side_by_side(results: list[DemoResult], wall_seconds: float) -> bool:
    return sum(sum(r.spent.values()) for r in results) > 1.2 * wall_seconds


def _camera_job(args: tuple) -> DemoResult:
    """One camera in a worker process (torch threads capped so that the workers share the cores). Its log
    lines and progress go to the parent through ``events``, which draws them. ``deadline`` is on
    ``time.monotonic``, which all processes share."""
    root, preset, deadline, seed, sequences, frames, threads, events = args
    import torch

    torch.set_num_threads(threads)
    return run_camera(root, preset, deadline, seed, sequences, frames,
                      log=lambda msg: events.put(("log", msg)),
                      progress=lambda label, done, total: events.put(("progress", label, done, total)))


def relay(events, log: Callable[[str], None] | None, progress: ProgressFn | None) -> int:
    """Hand every event waiting in ``events`` (a queue of ``("log", msg)`` and ``("progress", label, done,
    total)``) to ``log`` / ``progress``. Returns how many there were."""
    import queue

    n = 0
    while True:
        try:
            kind, *rest = events.get_nowait()
        except queue.Empty:
            return n
        n += 1
        if kind == "log":
            _say(log, *rest)
        elif progress is not None:
            progress(*rest)


def run_demo(root: Path, minutes: float = 10.0, cameras: list[str] | None = None, seed: int = 0,
             log: Callable[[str], None] | None = None, progress: ProgressFn | None = None,
             sequences: int = 5, frames: int = 30, jobs: int | None = None,
             clock=time.monotonic, started: float | None = None) -> tuple[Path, list[DemoResult]]:
    """The whole demo within ``minutes`` of wall time (a deadline: synthesis, training, evaluation, report).

    With several cameras and several cores the cameras run side by side in worker processes (one
    per camera, the cores split between them), each to the same deadline; otherwise one after the
    other, each with its share of the time left. Either way ``log`` gets the log lines and ``progress``
    every bar's state, in this process. ``clock``: for tests (in-process runs only; worker processes
    use ``time.monotonic``). ``started``: when the budget began on ``clock`` (default: now; the CLI passes
    the time the command started, so that its own start-up counts).
    """
    import os

    from .budget import Budget

    cams = cameras or list(CAMERAS)
    for c in cams:
        if c not in CAMERAS:
            raise UserError(f"--camera must be one of {', '.join(CAMERAS)}, got {c!r}")
    from .numeric import in_range

    minutes = in_range(minutes, "--minutes", 0, MAX_MINUTES, unit=" minutes")  # NaN, inf, 1e308: before any work
    if isinstance(seed, bool) or not isinstance(seed, int) or not 0 <= seed < 2**32:
        raise UserError(f"--seed must be an integer in 0..{2**32 - 1}, got {seed!r}")
    if frames < 3:  # synthesis says so too, but only once the folder and the workers exist
        raise UserError(f"--frames must be at least 3 (each sample needs t-1 and t+1), got {frames}")
    if sequences < 1:
        raise UserError(f"--sequences must be at least 1, got {sequences}")
    start = clock() if started is None else min(float(started), clock())
    budget = Budget(start + 60.0 * minutes, clock)
    root.mkdir(parents=True, exist_ok=True)
    cores = os.cpu_count() or 1
    jobs = max(1, min(len(cams), cores if jobs is None else jobs))
    deadline = budget.deadline - REPORT_RESERVE
    if jobs > 1:
        import multiprocessing as mp

        threads = max(1, cores // jobs)
        _say(log, f"running {', '.join(cams)} side by side ({jobs} processes, {threads} thread(s) each), "
                  f"all done by the {minutes:g}-minute deadline")
        ctx = mp.get_context("spawn")
        with ctx.Manager() as manager, ctx.Pool(jobs) as pool:
            events = manager.Queue()
            args = [(root, c, deadline, seed, sequences, frames, threads, events) for c in cams]
            pending = pool.map_async(_camera_job, args, chunksize=1)
            while not pending.ready():
                pending.wait(0.25)
                relay(events, log, progress)
            relay(events, log, progress)
            results = pending.get()
    else:
        results = []
        for i, c in enumerate(cams):
            share = (deadline - clock()) / (len(cams) - i)
            results.append(run_camera(root, c, clock() + share, seed, sequences, frames, log, progress, clock))
    return write_report(root, results, minutes, clock() - start), results
