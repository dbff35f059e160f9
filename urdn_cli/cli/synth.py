"""`urdn synth OUT`: write a synthetic driving dataset in the KITTI raw or WoodScape layout."""

from __future__ import annotations

from pathlib import Path

import typer

from .. import workspace
from ..errors import UserError
from .common import console, handle_errors, parse_size, print_json


def synth(
    out: Path = typer.Argument(..., help="Output folder (must not exist, or be empty)."),
    camera: str = typer.Option("kitti", "--camera",
                               help="Preset (kitti, kitti_rect, woodscape_fv) or a calibration file."),
    layout: str = typer.Option(None, "--layout",
                               help="kitti or woodscape (default: woodscape for woodscape_fv, else kitti)."),
    size: str = typer.Option(None, "--size",
                             help="Render the same lens at WxH (camera scaled by the pixel-centre rule)."),
    sequences: int = typer.Option(3, "--sequences",
                                  help="Number of sequences (drives); the last is held out for test."),
    frames: int = typer.Option(20, "--frames", help="Frames per sequence."),
    seed: int = typer.Option(0, "--seed", help="Random seed (the output is deterministic for a seed)."),
    fps: float = typer.Option(10.0, "--fps", help="Frame rate (KITTI: 10)."),
    dynamic: bool = typer.Option(False, "--dynamic", help="Add one independently moving car."),
    lidar_step: float = typer.Option(0.09, "--lidar-step",
                                     help="LiDAR azimuth step in degrees (thin it for small tests)."),
    threads: int = typer.Option(1, "--threads", help="Torch CPU threads while rendering."),
    as_json: bool = typer.Option(False, "--json", help="Print the summary as JSON on stdout."),
) -> None:
    """Render a procedural street (road, pavements, façades, cars, poles) along an ego trajectory and write
    images, dense depth/distance, LiDAR, odometry, timestamps, calibration and Eigen-style splits."""
    _synth(out, camera, layout, size, sequences, frames, seed, fps, dynamic, lidar_step, threads, as_json)


@handle_errors
def _synth(out, camera, layout, size, sequences, frames, seed, fps, dynamic, lidar_step, threads, as_json):
    from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeRemainingColumn

    from ..data.synthetic.writer import SynthOptions, synthesize

    size = size if size is not None else workspace.default("synth_size", None)
    wh = parse_size(size) if size else None
    if lidar_step <= 0 or lidar_step > 10:
        raise UserError(f"--lidar-step must be in (0, 10] degrees, got {lidar_step}")
    opts = SynthOptions(out=Path(out), camera=camera, layout=layout, size=wh, sequences=sequences, frames=frames,
                        seed=seed, fps=fps, dynamic=dynamic, lidar_azimuth_step=lidar_step, threads=threads)
    bar = Progress(TextColumn("synth"), BarColumn(), MofNCompleteColumn(), TimeRemainingColumn(),
                   console=console(stderr=True), transient=as_json)
    task = None

    def progress(done: int, total: int) -> None:  # the bar starts with the first frame (after checks)
        nonlocal task
        if task is None:
            bar.start()
            task = bar.add_task("render", total=total)
        bar.update(task, completed=done, total=total)

    try:
        summary = synthesize(opts, progress)
    finally:
        bar.stop()
    if as_json:
        print_json(summary)
        return
    from rich.table import Table

    cam = summary["camera"]
    t = Table(title=f"synthetic {summary['layout']} dataset", show_header=False)
    t.add_row("folder", summary["out"])
    t.add_row("camera", f"{cam['model']} {cam['width']}x{cam['height']}")
    if "rectified_camera" in summary:
        rc = summary["rectified_camera"]
        t.add_row("rectified", f"{rc['model']} {rc['width']}x{rc['height']} (_sync drives)")
    t.add_row("sequences x frames", f"{summary['sequences']} x {summary['frames']}")
    t.add_row("frames rendered", str(summary["rendered"]))
    t.add_row("splits (eigen)", ", ".join(f"{k} {v}" for k, v in summary["splits"].items()))
    console().print(t)


def register(app: typer.Typer) -> None:
    """Add this module's commands to the root app."""
    app.command("synth")(synth)
