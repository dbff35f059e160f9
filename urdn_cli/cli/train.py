"""``urdn train``: self-supervised, scale-aware training on raw distorted video (also under torchrun)."""

from __future__ import annotations

from pathlib import Path

import typer

from .common import handle_errors, print_json


def register(app: typer.Typer) -> None:
    """Add ``urdn train`` to the root app."""
    app.command("train")(train)


@handle_errors
def train(
    config: Path | None = typer.Option(None, "--config", help="TOML training config (see `urdn train --help`)."),
    preset: str | None = typer.Option(None, "--preset", help="tiny | paper (default: paper, or the config's)."),
    data: Path | None = typer.Option(None, "--data", help="Dataset root (default: urdn.toml [workspace].data)."),
    calib: Path | None = typer.Option(None, "--calib", help="Calibration file overriding the dataset's camera."),
    camera: str | None = typer.Option(None, "--camera", help="Camera id inside --calib."),
    run_dir: Path | None = typer.Option(None, "--run-dir", help="Run folder (default: runs/<preset>)."),
    resume: bool = typer.Option(False, "--resume", help="Continue from RUN_DIR/checkpoints/last.pt."),
    set_: list[str] = typer.Option([], "--set", help="Override a config key: section.key=value (repeatable)."),
    json_out: bool = typer.Option(False, "--json", help="Print the run summary as JSON on stdout."),
    quiet: bool = typer.Option(False, "--quiet", help="No progress display."),
) -> None:
    """Train the depth and pose networks on raw distorted (or fisheye) video.

    Config sections and keys: [data] root calib camera split size raw augment min_speed luts cache
    workers; [model] encoder_layers pretrained (imagenet | PATH) pose_pretrained output min_depth
    max_depth; [loss] ssim_weight smoothness
    consistency percentile num_scales; [ablation] backward_sequence super_resolution cross_sequence
    automask clipping; [optim] lr batch_size epochs max_steps weight_decay lookahead_k lookahead_alpha
    pct_start div_factor final_div_factor grad_clip; [run] preset seed device log_every sample_every
    checkpoint_every keep_epochs validate val_every_steps val_max_images amp channels_last.
    """
    from .. import workspace
    from ..errors import UserError
    from ..train.config import build
    from ..train.trainer import Trainer, open_training_data

    ws = workspace.load()
    overrides: dict = {"data": {}}
    if data is not None:
        overrides["data"]["root"] = str(data)
    if calib is not None:
        overrides["data"]["calib"] = str(calib)
    if camera is not None:
        overrides["data"]["camera"] = camera
    if preset is not None and preset not in ("tiny", "paper"):
        raise UserError(f"--preset must be tiny or paper, got {preset!r}")
    if config is not None and not config.is_file():
        raise UserError("config file not found", config)
    cfg = build(preset, ws, config, set_, overrides)
    if run_dir is None:
        given = (ws.get("workspace", {}) or {}).get("run_dir")
        run_dir = Path(given) if given else Path("runs") / cfg.run.preset
    if not resume and (run_dir / "checkpoints" / "last.pt").exists():
        raise UserError("this run folder already holds a run; pass --resume or choose another --run-dir", run_dir)
    td = open_training_data(cfg)
    from ..nets.encoder import check_pretrained

    check_pretrained(cfg.model.pretrained, cfg.model.pose_pretrained, cfg.model.encoder_layers)  # before training
    summary = Trainer(cfg, run_dir, td, resume=resume, show_progress=not quiet and not json_out).run()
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
