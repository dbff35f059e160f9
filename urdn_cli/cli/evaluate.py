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
    gt: str | None = typer.Option(None, "--gt", help="Ground truth: velodyne, improved, dense (default: improved "
                                  "for eigen_benchmark, as Monodepth2; else velodyne)."),
    mask: str | None = typer.Option(None, "--mask", help="garg (min<gt<max in Garg's crop; a raw camera: the pixels "
                                    "whose rays fall in the rectified crop), positive (gt>0, Monodepth2's for "
                                    "eigen_benchmark) or range (min<gt<max). Default: positive for improved GT, "
                                    "range for fisheye and WoodScape, else garg."),
    camera: str | None = typer.Option(None, "--camera", help="raw (distorted) or rectified frames and projection."),
    median_scaling: bool = typer.Option(False, "--median-scaling", help="Per-image median scaling."),
    min_depth: float | None = typer.Option(None, "--min-depth", help="Default 1e-3 m."),
    max_depth: float | None = typer.Option(None, "--max-depth", help="Default 80 m (fisheye: 40 m)."),
    kind: str | None = typer.Option(None, "--kind", help="What --predictions holds: depth or disparity."),
    split_file: Path | None = typer.Option(None, "--split-file", help="A split file instead of --split."),
    cache_dir: Path | None = typer.Option(None, "--cache-dir", help="GT cache (default <data>/.urdn_cache; "
                                    "$XDG_CACHE_HOME/urdn or ~/.cache/urdn when the data folder is read-only, "
                                    "said on stderr)."),
    no_cache: bool = typer.Option(False, "--no-cache", help="Project the ground truth again, store nothing."),
    rounding: str | None = typer.Option(None, "--rounding", help="Pixel rounding: kitti (Monodepth2's round−1, "
                                        "the rectified default) or centre (urdn's, the raw and WoodScape default)."),
    workers: int | None = typer.Option(None, "--workers", min=1, help="Threads projecting LiDAR scans "
                                       "(default: one per core, at most 8)."),
    device: str = typer.Option("cpu", "--device", help="Device for --checkpoint (cpu, cuda)."),
    batch: int = typer.Option(8, "--batch", min=1, help="Batch size for --checkpoint."),
    any_camera: bool = typer.Option(False, "--any-camera", help="Run a camera-blind checkpoint on a lens it was "
                                    "not trained for; a baseline, not a deployment."),
    luts: Path | None = typer.Option(None, "--luts", help="--checkpoint (camera-conditioned): folder of the ray "
                                     "tables of the split's cameras, under training's content key (default: "
                                     "\\[workspace].luts, else luts/ beside urdn.toml, else ./luts)."),
    crop: str | None = typer.Option(None, "--crop", help="WoodScape: the car-body crops the predictions are "
                                    "at (data.crop syntax: default, none, [CarN.]CAM=l,t,r,b); the ground "
                                    "truth is cut to them. (default: a checkpoint's data.crop; whole images "
                                    "for --predictions)"),
    as_json: bool = typer.Option(False, "--json", help="Print the JSON report on stdout."),
    report_path: Path | None = typer.Option(None, "--report", help="Write the JSON report here."),
    per_image: Path | None = typer.Option(None, "--per-image", help="Write per-image metrics (CSV) here."),
    plot: Path | None = typer.Option(None, "--plot", help="Write error-vs-distance and an error map (PNG)."),
    task: str = typer.Option("depth", "--task", help="depth, or pose: a KITTI odometry --sequence's trajectory "
                             "(--predictions: KITTI or TUM poses; --checkpoint: its pose network) against "
                             "poses/NN.txt: Monodepth2's 5-frame ATE (aligned and metric), KITTI's t_err/r_err."),
    sequence: str | None = typer.Option(None, "--sequence", help="--task pose: the sequence (09, 10, ...)."),
) -> None:
    """Evaluate depth predictions on a split (Monodepth2's protocol; KITTI raw, rectified or fisheye)."""
    from .. import workspace
    from ..errors import UserError
    from ..evaluate import evaluate
    from ..evaluate import report as R

    if task not in ("depth", "pose"):
        raise UserError(f"--task must be depth or pose, got {task!r}")
    if checkpoint is not None:
        from ..devices import check_device

        check_device(device)  # before any file is read
    if task == "pose":
        return _eval_pose(data, sequence, predictions, checkpoint, device, batch, report_path, as_json)
    r = workspace.resolve({"data": data, "gt": gt or None, "camera": camera or None, "cache_dir": cache_dir,
                           "min_depth": min_depth, "max_depth": max_depth, "rounding": rounding or None}, "eval",
                          {}, shared=("data",))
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
        workers=workers, details=plot is not None or per_image is not None, crop=crop, mask=mask,
        any_camera=any_camera, luts=luts,
    )
    if report_path is not None:
        R.write_report(result.report, report_path)
    if per_image is not None:
        R.write_per_image_csv(result.per_image, per_image)
    if plot is not None:
        R.write_plot(result, plot)
    for w in result.warnings:
        typer.echo(f"warning: {w}", err=True)
    cached = result.report["ground_truth"]["cache"]
    if cache_dir is None and cached and Path(cached).parent != Path(root) / ".urdn_cache":
        typer.echo(f"note: {root} is not writable: the ground-truth cache is {cached}", err=True)
    if as_json:
        print_json(result.report)
        return
    out = console()
    out.print(R.table(result.report))
    rep = result.report
    if rep["median_ratio"]:
        mr = rep["median_ratio"]
        out.print(f"scaling ratios: med {mr['median']:.3f} | std {mr['std']:.3f}")
    by = rep.get("by_calibration") or {}
    best = rep.get("best_constant") or (next(iter(by.values())).get("best_constant") if len(by) == 1 else None)
    if best:  # the floor (one constant depth for every pixel); per calibration it is the table's last column
        out.print(f"best constant: {best['value_m']:.2f} m everywhere scores abs rel {best['abs_rel']:.3f}, "
                  f"a1 {best['a1']:.3f} (the model must beat it)")
    wrote = [str(p) for p in (report_path, per_image, plot) if p is not None]
    if wrote:
        out.print(f"wrote {', '.join(wrote)}", markup=False, highlight=False)
    if rep["scale_aware"] is False:
        out.print("[yellow]note:[/] the model is scale-ambiguous (trained without odometry)")
    if rep.get("car_body_crop"):
        out.print("note: each WoodScape image was cut to the car-body crop of its car and camera "
                  f"({'the checkpoint trained at' if checkpoint is not None else '--crop'}); scored inside it")
    gtinfo = rep["ground_truth"]
    if gtinfo["cache"]:
        out.print(f"ground truth {'read from' if gtinfo['from_cache'] else 'cached in'} {gtinfo['cache']}")


def _eval_pose(data, sequence, predictions, checkpoint, device, batch, report_path, as_json) -> None:
    """``urdn eval --task pose`` (``evaluate.trajectory.evaluate_pose``)."""
    from .. import workspace
    from ..errors import UserError
    from ..evaluate import report as R
    from ..evaluate.trajectory import evaluate_pose, pose_inputs
    from ..fsutil import refuse_overwrite

    root = workspace.resolve({"data": data}, shared=("data",))["data"]
    if root is None:
        raise UserError("no dataset: give --data ROOT (or set [workspace].data in urdn.toml)")
    if sequence is None:
        raise UserError("--task pose needs --sequence NN (a KITTI odometry sequence with poses/NN.txt)")
    refuse_overwrite({"--report": report_path}, {"--predictions": predictions, "--checkpoint": checkpoint,
                                                 **pose_inputs(Path(root), sequence)})
    rep = evaluate_pose(Path(root), sequence, predictions, checkpoint, batch=batch, device=device)
    if report_path is not None:
        R.write_report(rep, report_path)
    for w in rep["warnings"]:
        typer.echo(f"warning: {w}", err=True)
    if as_json:
        print_json(rep)
        return
    k = rep["kitti"]
    kitti = ("t_err -, r_err - (no segment of 100 m)" if k["segments"] == 0 else
             f"t_err {k['t_err']:.2f} %, r_err {k['r_err']:.2f} deg/100 m over {k['segments']} segments")
    console().print(f"sequence {rep['sequence']} ({rep['frames']} frames, {rep['length_m']:.1f} m): "
                    f"ATE {rep['ate']['mean']:.4f} ± {rep['ate']['std']:.4f} m (scale-aligned), "
                    f"{rep['ate_metric']['mean']:.4f} ± {rep['ate_metric']['std']:.4f} m (metric); {kitti}")


def _tracker(err, quiet: bool):
    """A ``track(items, description)`` showing a rich progress bar on stderr."""

    def track(items, description):
        if quiet or len(items) < 2:
            yield from items
            return
        from .common import progress_bar

        with progress_bar(console=err, transient=True) as bar:
            yield from bar.track(items, description=description)

    return track


def register(app: typer.Typer) -> None:
    """Add ``urdn eval``."""
    app.command("eval")(_eval)
