"""``urdn demo``: synthesise, bake, train, evaluate and predict on built-in synthetic data; write a report."""

from __future__ import annotations

import time
from pathlib import Path

import typer

from .common import console, handle_errors, print_json, progress_bar


def register(app: typer.Typer) -> None:
    """Add ``urdn demo`` to the root app."""
    app.command("demo")(demo)


@handle_errors
def demo(
    folder: Path = typer.Argument(Path("urdn-demo"), help="Where to write data, runs and report.md."),
    minutes: float = typer.Option(10.0, "--minutes",
                                  help="Wall-clock budget in minutes for the whole run: synthesis (or reuse of "
                                       "the data a previous run rendered), training (stopped at a deadline), "
                                       "evaluation and the report."),
    camera: list[str] = typer.Option([], "--camera", help="kitti and/or woodscape_fv (default: both)."),
    seed: int = typer.Option(0, "--seed", help="Random seed for data and training."),
    sequences: int = typer.Option(5, "--sequences", help="Sequences per dataset (the last is held out)."),
    frames: int = typer.Option(30, "--frames", help="Frames per sequence."),
    jobs: int | None = typer.Option(None, "--jobs", help="Cameras run side by side (default: one per core)."),
    json_out: bool = typer.Option(False, "--json", help="Print the result as JSON on stdout."),
) -> None:
    """Run the whole pipeline on a KITTI-like distorted camera and a 190° fisheye; write DIR/report.md."""
    started = time.monotonic()  # the budget counts from here (the command's own imports included)
    from rich.progress import BarColumn, MofNCompleteColumn, TextColumn, TimeElapsedColumn

    from ..demo import run_demo

    err = console(stderr=True)
    with progress_bar(TextColumn("{task.description}"), BarColumn(), MofNCompleteColumn(), TimeElapsedColumn(),
                  console=err, disable=json_out) as bars:
        tasks: dict[str, int] = {}

        def log(msg: str) -> None:
            err.print(msg, markup=False, highlight=False)  # "[kitti] ..." is text, not rich markup

        def progress(label: str, done: int, total: int) -> None:
            if label not in tasks:
                tasks[label] = bars.add_task(label, total=total)
            bars.update(tasks[label], completed=done, total=total)

        report, results = run_demo(folder, minutes, camera or None, seed, log=log, progress=progress,
                                   sequences=sequences, frames=frames, jobs=jobs, started=started)
    wall = time.monotonic() - started
    if json_out:
        print_json({"report": str(report), "budget_seconds": 60.0 * minutes, "wall_seconds": round(wall, 1),
                    "cameras": [
            {"preset": r.preset, "metrics": r.report["metrics"], "checkpoint": str(r.checkpoint),
             "steps": r.steps, "best_constant_abs_rel": r.best_constant_abs_rel, "seconds": r.spent,
             "frames": r.frames, "reused_data": r.reused, "deadline_reached": r.deadline_reached,
             "notes": r.notes} for r in results]})
        return
    from rich.table import Table

    t = Table(title="urdn demo: held-out sequence vs LiDAR, no median scaling")
    for col in ("camera", "abs_rel", "rmse", "a1", "best constant abs_rel"):
        t.add_column(col)
    for r in results:
        m = r.report["metrics"]
        bc = "" if r.best_constant_abs_rel is None else f"{r.best_constant_abs_rel:.3f}"
        t.add_row(r.preset, f"{m['abs_rel']:.3f}", f"{m['rmse']:.2f}", f"{m['a1']:.3f}", bc)
    c = console()
    c.print(t)
    for r in results:
        phases = ", ".join(f"{k} {v:.0f} s" for k, v in r.spent.items())
        c.print(f"{r.preset}: {phases}; {r.steps} steps" + (" (stopped at the deadline)" if r.deadline_reached else "")
                + "".join(f"; {n}" for n in r.notes), markup=False, highlight=False)
    c.print(f"budget {60 * minutes:.0f} s, wall time {wall:.0f} s; report: {report}", markup=False,
            highlight=False)
