"""``urdn predict``: run a checkpoint's depth network on raw frames; write metres (.npy) and a colour map (.png)."""

from __future__ import annotations

from pathlib import Path

import typer

from .common import console, handle_errors, print_json, progress_bar


@handle_errors
def _predict(
    inputs: list[Path] = typer.Argument(..., help="Images, folders of images, or videos.", show_default=False),
    checkpoint: Path = typer.Option(..., "--checkpoint", help="A urdn training checkpoint (.pt)."),
    out: Path = typer.Option(Path("predictions"), "--out", help="Output folder."),
    calib: Path | None = typer.Option(None, "--calib", help="The images' calibration, any format urdn reads "
                                      "(default: calib in urdn.toml). A camera-conditioned checkpoint runs on its "
                                      "camera maps (its ray table baked once into --luts); a camera-blind one warns "
                                      "how far it is from the training camera and refuses another lens family."),
    camera_id: str | None = typer.Option(None, "--camera", help="Camera id inside --calib (KITTI 02, ...)."),
    any_camera: bool = typer.Option(False, "--any-camera", help="Run a camera-blind checkpoint on a lens it was "
                                    "not trained for; a baseline, not a deployment."),
    luts: Path | None = typer.Option(None, "--luts", help="Folder of ray tables for --calib's camera maps, under "
                                     "training's content key (default: \\[workspace].luts, else luts/ beside "
                                     "urdn.toml, else ./luts)."),
    batch: int = typer.Option(4, "--batch", min=1, help="Images per forward pass."),
    device: str = typer.Option("cpu", "--device", help="cpu, cuda, cuda:1, ..."),
    max_px: float = typer.Option(0.5, "--warn-px", help="Warn when the calibration moves pixels more than this."),
    as_json: bool = typer.Option(False, "--json", help="Print what was written as JSON on stdout."),
    poses: bool = typer.Option(False, "--poses", help="Run the pose network instead along one sequence (a KITTI "
                               "odometry sequences/NN folder, or a folder of frames) and write its trajectory."),
    side: str = typer.Option("l", "--side", help="--poses on sequences/NN: l (image_2) or r (image_3)."),
    fmt: str = typer.Option("both", "--format", help="--poses: kitti (<NN>.txt, as poses/NN.txt), tum "
                            "(<NN>.tum.txt) or both."),
    speed: Path | None = typer.Option(None, "--speed", help="--poses: a speed.csv (timestamp,speed rows, s and m/s, "
                                      "on the sequence's clock): each step's length from it, as training sets it "
                                      "(a metric trajectory)."),
    crop: str | None = typer.Option(None, "--crop", help="WoodScape images (<id>_<cam>.png): the car-body crops "
                                    "to cut them to before resizing (data.crop syntax; none: whole images). "
                                    "(default: the checkpoint's data.crop)"),
    input_size: bool = typer.Option(False, "--input-size", help="Depth at each input's own size (bilinear on "
                                    "pixel centres: the training camera is the input's lens scaled)."),
    side_by: bool = typer.Option(False, "--side-by-side", help="Also <stem>_side.png: the input beside its colour "
                              "map."),
    video: Path | None = typer.Option(None, "--video", help="Also a side-by-side video of the inputs in order "
                                      "(mp4v), e.g. OUT.mp4."),
    fps: float = typer.Option(10.0, "--fps", help="--video: frames per second."),
    ply: bool = typer.Option(False, "--ply", help="Also <stem>.ply: a point cloud in the camera frame, metres, "
                             "coloured by the image, from the rays of --calib (else the checkpoint's camera) at "
                             "the input's size."),
) -> None:
    """Predict metric depth (distance for fisheye models) on raw frames at the checkpoint's training size."""
    from .. import workspace
    from ..devices import check_device
    from ..evaluate import predict as P
    from ..nets import load_predictor

    check_device(device)  # before any file is read
    if poses:
        return _predict_poses(inputs, checkpoint, out, side, fmt, batch, device, as_json, speed)
    from ..limits import MAX_SIDE
    from ..numeric import in_range

    max_px = in_range(max_px, "--warn-px", 0, MAX_SIDE, lo_open=False, unit=" px")
    fps = in_range(fps, "--fps", 0, 1000, unit=" frames/s")  # --video's rate, checked before any file is read
    from ..evaluate.outputs import expand_videos

    images = P.collect_images(expand_videos(inputs))  # a video: its frames, decoded once into the cache
    r = workspace.resolve({"calib": calib, "camera": camera_id}, "predict", shared=("calib", "camera"),
                          paired={"camera": "calib"})
    calib, camera_id = r["calib"], r["camera"]
    from ..fsutil import refuse_overwrite

    refuse_overwrite([("--out", q) for p in images for q in P.output_paths(p, out)],
                     [*(("IMAGE", p) for p in images), ("--checkpoint", checkpoint), ("--calib", calib)])
    extras = input_size or side_by or ply or video is not None  # evaluate/outputs.py writes these
    if extras:
        from ..evaluate import outputs as O

        refuse_overwrite([*(("--out", q) for p in images for q in O.output_files(p, out, side_by, ply)),
                          *((("--video", video),) if video is not None else ())],
                         [*(("IMAGE", p) for p in images), ("--checkpoint", checkpoint), ("--calib", calib)])
    pred = load_predictor(checkpoint, device=device)
    spec = crop if crop is not None else P.checkpoint_crop(pred)
    boxes = P.prediction_crops(images, spec)
    cut = sum(b is not None for b in boxes)
    warnings = []
    diff = given = maps = served = None
    if calib is not None:
        from ..calib import read_camera
        from ..nets.deploy import check_blind

        lens = read_camera(calib, camera=camera_id)
        given = lens.cropped(*boxes[0]) if boxes[0] is not None else lens  # the first image's crop, if any
        warning = check_blind(pred.checkpoint, given, calib, any_camera)  # a lens it cannot serve: refused here
        warnings += [warning] if warning else []
        diff, warning = P.calibration_warning(pred.camera, given, calib, max_px)
        if pred.camera_input == "none":
            warnings += [warning] if warning else []
        else:  # camera-conditioned: every image runs on its own (cropped) camera's maps
            from ..nets.deploy import ServedCameras

            served = ServedCameras(pred, luts)
            maps = [served.maps(lens if b is None else lens.cropped(*b)) for b in boxes]
    from ..evaluate.outputs import size_warnings

    # an image of another shape than its camera's (crops are the training camera's own shape): said once the
    # images are predicted, so that an image that fails to decode is still the one line on stderr
    shapes = size_warnings(pred.camera, images, given) if not cut else []
    for w in warnings:
        typer.echo(f"warning: {w}", err=True)
    if served is not None:
        typer.echo(f"note: the camera-conditioned checkpoint runs on the camera maps of {calib}"
                   + (f" (ray table {', '.join(served.tables)})" if served.tables else " (its own camera)"), err=True)
    if cut:
        typer.echo(f"note: {cut} WoodScape image(s) cut to the car-body crop of their car and camera (data.crop = "
                   f"{spec!r}{'' if crop is not None else ', as the checkpoint trained'}) before resizing", err=True)
    from rich.progress import BarColumn, MofNCompleteColumn, TextColumn, TimeRemainingColumn

    from .synth import rate_column

    columns = (TextColumn("predict"), BarColumn(), MofNCompleteColumn(), rate_column(), TimeRemainingColumn())
    with progress_bar(*columns, console=console(stderr=True), transient=True, disable=len(images) < 2) as bar:
        task = bar.add_task("predicting", total=len(images))
        if extras:
            written = O.predict_outputs(pred, images, out, batch, input_size, side_by, ply, video, fps, given,
                                        advance=lambda n: bar.advance(task, n), boxes=boxes, maps=maps)
        else:
            written = P.predict_images(pred, images, out, batch, advance=lambda n: bar.advance(task, n), boxes=boxes,
                                       cameras=maps)
    for w in shapes:
        typer.echo(f"warning: {w}", err=True)
    warnings += shapes
    if as_json:
        print_json({"checkpoint": str(checkpoint), "size": list(pred.size), "output": pred.output,
                    "camera_input": pred.camera_input, "camera_tables": None if served is None else served.tables,
                    "calibration_difference": diff, "warnings": warnings, "files": written,
                    "car_body_crop": {"spec": spec, "images": cut},
                    "video": None if video is None else str(video)})
        return
    from rich.table import Table

    t = Table(title=f"{len(written)} image(s) at {pred.size[0]}x{pred.size[1]} → {out}  ({pred.output}, metres)")
    for c in ("image", "min", "median", "max"):
        t.add_column(c, justify="left" if c == "image" else "right")
    for w in written[:20]:
        t.add_row(Path(w["image"]).name, f"{w['min']:.2f}", f"{w['median']:.2f}", f"{w['max']:.2f}")
    if len(written) > 20:
        t.add_row(f"… {len(written) - 20} more", "", "", "")
    console().print(t)


def _predict_poses(inputs: list[Path], checkpoint: Path, out: Path, side: str, fmt: str, batch: int, device: str,
                   as_json: bool, speed: Path | None = None) -> None:
    """``urdn predict --poses``: the trajectory of one sequence (``evaluate.trajectory``)."""
    from ..errors import UserError
    from ..evaluate import trajectory as T
    from ..fsutil import refuse_overwrite

    if len(inputs) != 1:
        raise UserError(f"--poses takes one sequence folder, got {len(inputs)} inputs")
    if fmt not in T.FORMATS:
        raise UserError(f"--format must be one of {', '.join(T.FORMATS)}, got {fmt!r}")
    src = T.sequence_input(inputs[0], side)
    names = {"kitti": [".txt"], "tum": [".tum.txt"], "both": [".txt", ".tum.txt"]}[fmt]
    refuse_overwrite([("--out", out / f"{src.name}{x}") for x in names],
                     [*T.protected_files(src), ("--checkpoint", checkpoint), ("--speed", speed)])
    steps = None if speed is None else T.read_speed(speed, src)
    poses, info = T.predict_trajectory(checkpoint, src, batch, device, displacements=steps)
    for w in info["warnings"]:
        typer.echo(f"warning: {w}", err=True)
    files = T.write_trajectory(out, src.name, poses, src.times, fmt)
    if as_json:
        print_json({**info, "files": files, "path_m": float(T.O.trajectory_distances(poses)[-1])})
        return
    console().print(f"{info['frames']} frames → {', '.join(files)}  (poses of {info['frame']})")


def register(app: typer.Typer) -> None:
    """Add ``urdn predict``."""
    app.command("predict")(_predict)
