"""``urdn eval``: Eigen metrics of predictions (a file, or a checkpoint run on the split) against
LiDAR, improved or dense ground truth, with Monodepth2's protocol."""

from __future__ import annotations

from pathlib import Path

import typer

from .common import console, handle_errors, print_json


@handle_errors
def _eval(
    split: str = typer.Option("eigen", "--split", help="Split name: <data>/splits/<name>/test_files.txt."),
    data: Path | None = typer.Option(None, "--data", help="Dataset root (default: data in urdn.toml)."),
    predictions: Path | None = typer.Option(None, "--predictions", help=".npy/.npz N×H×W, split order."),
    checkpoint: Path | None = typer.Option(None, "--checkpoint", help="Run this checkpoint on the split's frames."),
    gt: str | None = typer.Option(None, "--gt", help="Ground truth: velodyne (default), improved, dense."),
    camera: str | None = typer.Option(None, "--camera", help="raw (distorted) or rectified frames and projection."),
    median_scaling: bool = typer.Option(False, "--median-scaling", help="Per-image median scaling."),
    min_depth: float | None = typer.Option(None, "--min-depth", help="Default 1e-3 m."),
    max_depth: float | None = typer.Option(None, "--max-depth", help="Default 80 m (fisheye: 40 m)."),
    kind: str | None = typer.Option(None, "--kind", help="What --predictions holds: depth or disparity."),
    split_file: Path | None = typer.Option(None, "--split-file", help="A split file instead of --split."),
    cache_dir: Path | None = typer.Option(None, "--cache-dir", help="GT cache (default <data>/.urdn_cache)."),
    no_cache: bool = typer.Option(False, "--no-cache", help="Project the ground truth again, store nothing."),
    rounding: str | None = typer.Option(None, "--rounding", help="LiDAR pixel rounding: kitti (Monodepth2's "
                                        "round−1, KITTI default) or centre (urdn's, WoodScape default)."),
    workers: int | None = typer.Option(None, "--workers", min=1, help="Threads projecting LiDAR scans "
                                       "(default: one per core, at most 8)."),
    device: str = typer.Option("cpu", "--device", help="Device for --checkpoint (cpu, cuda)."),
    batch: int = typer.Option(8, "--batch", min=1, help="Batch size for --checkpoint."),
    crop: str | None = typer.Option(None, "--crop", help="WoodScape: the car-body crops the predictions are "
                                    "at (data.crop syntax: default, none, [CarN.]CAM=l,t,r,b); the ground "
                                    "truth is cut to them. (default: a checkpoint's data.crop; whole images "
                                    "for --predictions)"),
    as_json: bool = typer.Option(False, "--json", help="Print the JSON report on stdout."),
    report_path: Path | None = typer.Option(None, "--report", help="Write the JSON report here."),
    per_image: Path | None = typer.Option(None, "--per-image", help="Write per-image metrics (CSV) here."),
    plot: Path | None = typer.Option(None, "--plot", help="Write error-vs-distance and an error map (PNG)."),
) -> None:
    """Evaluate depth predictions on a split (Monodepth2's protocol; KITTI raw, rectified or fisheye)."""
    from .. import workspace
    from ..errors import UserError
    from ..evaluate import evaluate
    from ..evaluate import report as R

    r = workspace.resolve({"data": data, "gt": gt or None, "camera": camera or None, "cache_dir": cache_dir,
                           "min_depth": min_depth, "max_depth": max_depth, "rounding": rounding or None}, "eval",
                          {"gt": "velodyne"}, shared=("data",))
    root, gt, camera, cache_dir = r["data"], r["gt"], r["camera"], r["cache_dir"]
    if root is None:
        raise UserError("no dataset: give --data ROOT (or set [workspace].data in urdn.toml)")
    from ..data.splits import split_path
    from ..fsutil import refuse_overwrite

    named = split_file if split_file is not None else split_path(root, split, "test")
    refuse_overwrite({"--report": report_path, "--per-image": per_image, "--plot": plot},
                     {"--predictions": predictions, "--checkpoint": checkpoint,
                      "--split-file" if split_file is not None else "--split": named, "urdn.toml": workspace.find()})
    err = console(stderr=True)
    track = _tracker(err, quiet=False)
    result = evaluate(
        root, split=split, predictions=predictions, checkpoint=checkpoint, gt=gt, camera=camera,
        median_scaling=median_scaling,
        min_depth=r["min_depth"], max_depth=r["max_depth"],
        kind=kind, split_file=split_file, cache_dir=cache_dir, use_cache=not no_cache,
        device=device, batch=batch, track=track, rounding=r["rounding"],
        workers=workers, details=plot is not None or per_image is not None, crop=crop,
    )
    if report_path is not None:
        R.write_report(result.report, report_path)
    if per_image is not None:
        R.write_per_image_csv(result.per_image, per_image)
    if plot is not None:
        R.write_plot(result, plot)
    for w in result.warnings:
        typer.echo(f"warning: {w}", err=True)
    if as_json:
        print_json(result.report)
        return
    out = console()
    out.print(R.table(result.report))
    rep = result.report
    if rep["median_ratio"]:
        mr = rep["median_ratio"]
        out.print(f"scaling ratios: med {mr['median']:.3f} | std {mr['std']:.3f}")
    if rep["scale_aware"] is False:
        out.print("[yellow]note:[/] the model is scale-ambiguous (trained without odometry)")
    gtinfo = rep["ground_truth"]
    if gtinfo["cache"]:
        out.print(f"ground truth {'read from' if gtinfo['from_cache'] else 'cached in'} {gtinfo['cache']}")


def _tracker(err, quiet: bool):
    """A ``track(items, description)`` showing a rich progress bar on stderr."""

    def track(items, description):
        if quiet or len(items) < 2:
            yield from items
            return
        from rich.progress import track as rich_track

        yield from rich_track(items, description=description, console=err, transient=True)

    return track


def register(app: typer.Typer) -> None:
    """Add ``urdn eval``."""
    app.command("eval")(_eval)
