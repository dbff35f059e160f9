"""``urdn train``: self-supervised, scale-aware training on raw distorted video (also under torchrun)."""

from __future__ import annotations

from pathlib import Path

import typer

from ..train.config import PRESETS  # plain data (no torch): the presets are defined once, in train/config.py
from ..train.config_text import help_keys
from ..train.run_folder import RunFolder
from .common import handle_errors, print_json


class TrainDisplay:
    """``urdn train``'s progress bar and validation lines on stderr, drawn from the trainer's callbacks
    (``Trainer(on_step=…, on_log=…, on_validate=…)``): the trainer itself prints nothing."""

    def __init__(self, console=None) -> None:
        from .common import console as make_console

        self.console = console or make_console(stderr=True)
        self.bar = None
        self.task = None

    def on_step(self, done: int, total: int) -> None:
        if self.bar is None:
            from rich.progress import BarColumn, MofNCompleteColumn, TextColumn, TimeRemainingColumn

            from .common import progress_bar

            self.bar = progress_bar(TextColumn("[bold]train[/] epoch {task.fields[epoch]}"), BarColumn(),
                                    MofNCompleteColumn(), TextColumn("{task.fields[rate]} img/s {task.fields[terms]}"),
                                    TimeRemainingColumn(), console=self.console, transient=False)
            self.task = self.bar.add_task("train", total=total, completed=done, epoch=0, rate="-", terms="")
            self.bar.start()
        else:
            self.bar.update(self.task, completed=done)

    def on_log(self, rec: dict) -> None:
        if self.bar is None:
            return
        from ..train.terms import TERMS

        terms = " ".join(f"{k}={rec[k]:.4f}" for k in TERMS if k in rec)
        self.bar.update(self.task, completed=rec["step"], epoch=rec["epoch"], rate=f"{rec['img_per_s']:.1f}",
                        terms=terms)

    def on_validate(self, val: dict, epoch: int) -> None:
        m, c = val["metrics"], val["best_constant"]
        self.console.print(
            f"val epoch {epoch}: abs_rel {m['abs_rel']:.3f} (best constant {c['abs_rel']:.3f}) "
            f"rmse {m['rmse']:.2f} a1 {m['a1']:.3f}  [{val['n_images']} images, no median scaling]"
        )

    def close(self) -> None:
        if self.bar is not None:
            self.bar.stop()


def register(app: typer.Typer) -> None:
    """Add ``urdn train`` to the root app."""
    app.command("train")(train)


def _refuse_inputs_in_run(run_dir: Path, config: Path | None, cfg, ws_file: Path | None) -> None:
    """UserError when the run folder, or a file the trainer writes there (config.toml, metrics.jsonl),
    is one of the run's input files (--config, data.calib, data.lut, pretrained weights, urdn.toml)."""
    from ..fsutil import refuse_overwrite

    def named(value: str, *words: str) -> Path | None:
        return Path(value) if value and value not in words else None

    folder = RunFolder(run_dir)
    refuse_overwrite({"--run-dir": run_dir, "--run-dir config.toml": folder.config,
                      "--run-dir metrics.jsonl": folder.metrics},
                     {"--config": config, "data.calib": named(cfg.data.calib), "data.lut": named(cfg.data.lut),
                      "model.pretrained": named(cfg.model.pretrained, "imagenet"),
                      "model.pose_pretrained": named(cfg.model.pose_pretrained, "imagenet", "auto"),
                      "urdn.toml": ws_file})


def _header_printer(cfg, trainer, run_dir: Path, resume: bool, ws: dict):
    """A callable printing the run's header and warnings on stderr (``train/header.py``), worked out now."""
    from ..train.header import data_camera_ids, header
    from .common import console

    ws_path = str(ws["_path"]) if ws.get("_path") else None
    ids = data_camera_ids(trainer.data.root, trainer.data.train) if trainer.data.root else []
    lines, warnings = header(cfg, trainer, run_dir, resume, ws_path, ids)

    def show() -> None:
        err = console(stderr=True)
        for line in lines:
            err.print(line, markup=False, highlight=False, soft_wrap=True)
        for w in warnings:
            err.print(f"warning: {w}", style="yellow", markup=False, highlight=False, soft_wrap=True)

    return show


@handle_errors
def train(
    config: Path | None = typer.Option(None, "--config", help="TOML training config (see `urdn train --help`)."),
    preset: str | None = typer.Option(None, "--preset",
                                      help=f"{' | '.join(PRESETS)} (default: paper, or the config's)."),
    data: Path | None = typer.Option(None, "--data", help="Dataset root (default: urdn.toml \\[workspace].data)."),
    calib: Path | None = typer.Option(None, "--calib", help="Calibration file overriding the dataset's camera."),
    camera: str | None = typer.Option(None, "--camera", help="Camera id inside --calib."),
    run_dir: Path | None = typer.Option(None, "--run-dir", help="Run folder (default: runs/<preset>)."),
    resume: bool = typer.Option(False, "--resume", help="Continue from RUN_DIR/checkpoints/last.pt."),
    set_: list[str] = typer.Option([], "--set", help="Override a config key: section.key=value (repeatable)."),
    json_out: bool = typer.Option(False, "--json", help="Print the run summary as JSON on stdout."),
    quiet: bool = typer.Option(False, "--quiet", help="No progress display."),
    show_config: bool = typer.Option(False, "--show-config",
                                     help="Print every config key: its value, source and default (as TOML), "
                                          "and exit without training."),
) -> None:
    """Train the depth and pose networks on raw distorted (or fisheye) video (the help shown is ``_doc()``)."""
    from .. import workspace
    from ..errors import UserError, did_you_mean
    from ..train.config import build
    from ..train.trainer import Trainer
    from ..train.training_data import open_training_data

    ws = workspace.load()
    overrides: dict = {"data": {}}
    if data is not None:
        overrides["data"]["root"] = str(data)
    if calib is not None:
        overrides["data"]["calib"] = str(calib)
    if camera is not None:
        overrides["data"]["camera"] = camera
    if preset is not None and preset not in PRESETS:
        raise UserError(f"--preset must be one of {', '.join(PRESETS)}, got {preset!r}{did_you_mean(preset, PRESETS)}")
    if config is not None and not config.is_file():
        raise UserError("config file not found", config)
    cfg = build(preset, ws, config, set_, overrides)
    if show_config:
        from ..train.config_text import show

        typer.echo("\n".join(show(cfg, str(ws["_path"]) if ws.get("_path") else None)))
        return
    if run_dir is None:
        given = (ws.get("workspace", {}) or {}).get("run_dir")
        run_dir = Path(given) if given else Path("runs") / cfg.run.preset
    _refuse_inputs_in_run(run_dir, config, cfg, workspace.find())
    if not resume and RunFolder(run_dir).last.exists():
        raise UserError("this run folder already holds a run; pass --resume or choose another --run-dir", run_dir)
    td = open_training_data(cfg)
    for what, ds in (("train", td.train), ("val", td.val)):
        skipped = getattr(ds, "skipped", None) or []
        if skipped:
            line, why = skipped[0]
            typer.echo(f"warning: {len(skipped)} {what} split line(s) skipped, without frame t-1 or t+1 "
                       f"(first: {line!r}: {why})", err=True)
    from ..nets.encoder import check_pretrained

    check_pretrained(cfg.model.pretrained, cfg.model.pose_pretrained, cfg.model.encoder_layers)  # before training
    display = TrainDisplay() if not (quiet or json_out) else None
    hooks = {} if display is None else {"on_step": display.on_step, "on_log": display.on_log,
                                        "on_validate": display.on_validate}
    trainer = Trainer(cfg, run_dir, td, resume=resume, **hooks)
    if not quiet and trainer.dist.is_main:  # worked out now (a table is "baked now" before it is), printed
        trainer.on_start = _header_printer(cfg, trainer, run_dir, resume, ws)  # after the set-up's checks
    try:
        summary = trainer.run()
    finally:
        if display is not None:
            display.close()
    if json_out:
        print_json(summary)
        return
    from .common import console

    c = console()
    c.print(f"trained {summary['steps']} steps → {summary['checkpoint']}")
    if summary["scale_ambiguous"]:
        c.print("[yellow]no odometry: the run is scale-ambiguous (depths are up to an unknown scale)[/]")
    if summary["skipped_steps"]:
        c.print(f"skipped steps (nothing to learn or non-finite): {summary['skipped_steps']}")
    val = summary.get("validation")
    if val:
        m, b = val["metrics"], val["best_constant"]
        c.print(
            f"validation ({val['n_images']} images, no median scaling): abs_rel {m['abs_rel']:.3f} "
            f"vs best constant {b['abs_rel']:.3f}; rmse {m['rmse']:.2f} m; a1 {m['a1']:.3f}"
        )


def _doc() -> str:
    """``urdn train``'s help: a paragraph per config section, each key with its default (``config.key``)."""
    return "\n\n".join(["Train the depth and pose networks on raw distorted (or fisheye) video.",
                        "Config keys and their defaults (override with --set section.key=value; each key's "
                        "meaning, value and source: --show-config):", *help_keys()])


train.__doc__ = _doc()
