"""`urdn synth [OUT]`: write a synthetic driving dataset in the KITTI raw or WoodScape layout.

Defaults: flags, then ``urdn.toml`` (``[synth]`` table: camera, layout, size, sequences, frames, seed,
fps, dynamic, cars, speed_noise, speed_bias, stamp_noise, test_sequences, stereo, dates, focal_spread,
lidar_step, video, lens_zoo; OUT defaults to ``[workspace].data``), then the built-ins below.
``--lens-zoo N``: the same world through N drawn lenses (``data/synthetic/lens_zoo.py``).

The built-in size is ``half``: the camera's lens at half its native width and height (KITTI 696×256,
WoodScape FV 640×483), so that a first dataset renders in about a minute; ``--size native`` renders
the calibration's own size, ``--size WxH`` any other.
"""

from __future__ import annotations

import time
from pathlib import Path

import typer

from .. import workspace
from ..errors import UserError
from .common import console, handle_errors, parse_size, print_json, progress_bar

BUILTIN = {"camera": "kitti", "layout": None, "size": "half", "sequences": 3, "frames": 20, "seed": 0,
           "fps": None, "dynamic": False, "cars": 1, "speed_noise": 0.0, "speed_bias": 0.0, "stamp_noise": 0.0,
           "test_sequences": None, "stereo": False, "dates": 1, "focal_spread": 0.03, "lidar_step": 0.09,
           "video": False, "lens_zoo": 0}
MAX_FPS = 1000.0  # frames per second: beyond any camera urdn trains on


@handle_errors
def synth(
    out: Path = typer.Argument(None, help="Output folder (must not exist, or be empty); "
                                           "default: the workspace data folder of urdn.toml."),
    camera: str = typer.Option(None, "--camera",
                               help="Preset (kitti, kitti_rect, woodscape_fv) or a calibration file. (default: kitti)"),
    layout: str = typer.Option(None, "--layout",
                               help="kitti, woodscape (one camera, consecutive ids) or woodscape_release (four "
                                    "cameras, (previous, current) pairs, as the release ships); frames: one recording, "
                                    "images/ (or --video), calibration.yaml, times.txt, speed.csv (your own video's); "
                                    "odometry: KITTI odometry (sequences/NN, calib.txt, times.txt, poses/NN.txt). "
                                    "(default: woodscape for woodscape_fv, else kitti)"),
    size: str = typer.Option(None, "--size",
                             help="WxH: the same lens at that size (scaled by the pixel-centre rule); 'native': the "
                                  "calibration's own size; 'half': half of it. (default: half)"),
    sequences: int = typer.Option(None, "--sequences",
                                  help="Sequences (drives); whole ones are held out for val/test. (default: 3)"),
    frames: int = typer.Option(None, "--frames", help="Frames per sequence. (default: 20)"),
    seed: int = typer.Option(None, "--seed", help="Random seed (the output is deterministic for a seed). (default: 0)"),
    fps: float = typer.Option(None, "--fps",
                              help="Frame rate. (default: 10 for the KITTI layout, as KITTI raw; 30 for WoodScape)"),
    dynamic: bool = typer.Option(None, "--dynamic/--static",
                                 help="Add independently moving cars (--cars). (default: static)"),
    cars: int = typer.Option(None, "--cars",
                             help="With --dynamic: moving cars, 0..20 (the first oncoming, the second ahead in the "
                                  "ego lane at the ego's mean speed, the rest oncoming). (default: 1)"),
    speed_noise: float = typer.Option(None, "--speed-noise",
                                      help="Odometry: σ of white noise on every recorded speed, m/s. (default: 0)"),
    speed_bias: float = typer.Option(None, "--speed-bias",
                                     help="Odometry: σ of one relative speed-scale error per sequence (0.01 = 1 %%). "
                                          "(default: 0)"),
    stamp_noise: float = typer.Option(None, "--stamp-noise",
                                      help="σ of white noise on every recorded timestamp, seconds. (default: 0)"),
    test_sequences: int = typer.Option(None, "--test-sequences",
                                       help="Whole sequences in the test split. (default: 20 %% of --sequences)"),
    stereo: bool = typer.Option(None, "--stereo/--mono",
                                help="KITTI layout: also camera 03 (image_03, 'r' training lines). (default: mono)"),
    dates: int = typer.Option(None, "--dates",
                              help="KITTI layout, kitti camera: recording dates 1..5, each with its own (perturbed) "
                                   "calibration per camera, and Monodepth2's eigen_zhou split. (default: 1)"),
    focal_spread: float = typer.Option(None, "--focal-spread",
                                       help="With --dates: each later date's focal length × 1 ± this, at most 0.3. "
                                            "(default: 0.03)"),
    lidar_step: float = typer.Option(None, "--lidar-step",
                                     help="LiDAR azimuth step in degrees (thin it for small tests). (default: 0.09)"),
    video: bool = typer.Option(None, "--video/--images",
                               help="--layout frames: the frames as one video (frames.mp4, mp4v) instead of images/. "
                                    "(default: images)"),
    lens_zoo: int = typer.Option(None, "--lens-zoo",
                                 help="Render the same world through N lenses drawn at random (six families, 60-200 "
                                      "degrees; data/synthetic/lens_zoo.py), each its own WoodScape-layout dataset "
                                      "and calibration under OUT, at --size WxH (else 320x240). (default: off)"),
    threads: int = typer.Option(None, "--threads", min=1,
                                help="CPU threads for rendering (the output is the same at any count). "
                                     "(default: every core this process may use)"),
    as_json: bool = typer.Option(False, "--json", help="Print the summary as JSON on stdout."),
) -> None:
    """Render a procedural street (road, pavements, façades, cars, poles) along an ego trajectory and write
    images, dense depth/distance, LiDAR, odometry, timestamps, calibration and Eigen-style splits."""
    _synth(out, dict(camera=camera, layout=layout, size=size, sequences=sequences, frames=frames, seed=seed,
                     fps=fps, dynamic=dynamic, cars=cars, speed_noise=speed_noise, speed_bias=speed_bias,
                     stamp_noise=stamp_noise, test_sequences=test_sequences, stereo=stereo, dates=dates,
                     focal_spread=focal_spread, lidar_step=lidar_step, video=video, lens_zoo=lens_zoo), threads,
           as_json)


def _resolve(given: dict, out: Path | None) -> tuple[Path, dict]:
    ws = workspace.load()
    table = workspace.section("synth")
    unknown = sorted(set(table) - set(BUILTIN))
    if unknown:
        raise UserError(f"[synth] has unknown key {unknown[0]!r} (known: {', '.join(BUILTIN)})", ws.get("_path"))
    opts = workspace.resolve({k: given[k] for k in BUILTIN}, "synth", BUILTIN)
    del opts["_from"]
    out = workspace.resolve({"data": out}, shared=("data",))["data"]
    if out is None:
        raise UserError("give OUT (the folder to write), or set [workspace].data in urdn.toml")
    return Path(out), opts


@handle_errors
def _synth(out: Path | None, given: dict, threads: int, as_json: bool) -> None:
    from rich.progress import BarColumn, MofNCompleteColumn, TextColumn, TimeRemainingColumn

    from ..data.synthetic.parallel import default_threads
    from ..data.synthetic.writer import SynthOptions, synthesize

    out, o = _resolve(given, out)
    from ..fsutil import refuse_overwrite

    cam_file = Path(str(o["camera"]))
    refuse_overwrite({"OUT": out}, {"--camera": cam_file if cam_file.is_file() else None})
    zoo = o["lens_zoo"]
    if isinstance(zoo, bool) or not isinstance(zoo, int):
        raise UserError(f"--lens-zoo must be an integer, got {zoo!r}")
    if zoo and (given["camera"] is not None or given["layout"] is not None):
        raise UserError("--lens-zoo draws its own lenses into the WoodScape layout: leave out --camera and --layout")
    wh = (resolve_size(o["size"], str(o["camera"])) if not zoo
          else None if str(o["size"]).strip().lower() in ("half", "native") else parse_size(str(o["size"])))
    threads = threads or default_threads()
    from ..numeric import in_range

    step = in_range(o["lidar_step"], "--lidar-step", 0, 10, unit=" degrees")
    if o["fps"] is not None:
        o["fps"] = in_range(o["fps"], "--fps", 0, MAX_FPS, unit=" frames/s")
    seed = o["seed"]
    if isinstance(seed, bool) or not isinstance(seed, int) or not 0 <= seed < 2**32:
        raise UserError(f"--seed must be an integer in 0..{2**32 - 1}, got {seed!r}")
    for k in ("speed_noise", "speed_bias", "stamp_noise", "focal_spread"):  # a urdn.toml value may be any type
        o[k] = in_range(o[k], "--" + k.replace("_", "-"))  # finite here; synthesize checks each one's range
    for k in ("sequences", "frames", "dates", "cars", "test_sequences"):
        if o[k] is not None and (isinstance(o[k], bool) or not isinstance(o[k], int)):
            raise UserError(f"--{k.replace('_', '-')} must be an integer, got {o[k]!r}")
    opts = SynthOptions(out=out, camera=str(o["camera"]), layout=o["layout"], size=wh, sequences=int(o["sequences"]),
                        frames=int(o["frames"]), seed=int(o["seed"]),
                        fps=None if o["fps"] is None else float(o["fps"]), dynamic=bool(o["dynamic"]),
                        cars=int(o["cars"]), speed_noise=float(o["speed_noise"]), speed_bias=float(o["speed_bias"]),
                        stamp_noise=float(o["stamp_noise"]),
                        test_sequences=None if o["test_sequences"] is None else int(o["test_sequences"]),
                        stereo=bool(o["stereo"]), dates=int(o["dates"]), focal_spread=float(o["focal_spread"]),
                        lidar_azimuth_step=step, threads=threads,
                        extra={"video": bool(o["video"])})
    from ..data.layouts import synthesizers

    if opts.extra["video"] and not getattr(synthesizers().get(opts.layout), "video", False):
        raise UserError("--video writes the frames layout's recording as a video: add --layout frames")
    bar = progress_bar(TextColumn("synth"), BarColumn(), MofNCompleteColumn(), rate_column(), TimeRemainingColumn(),
                   console=console(stderr=True), transient=as_json)
    task = None

    def progress(done: int, total: int) -> None:  # the bar starts with the first frame (after checks)
        nonlocal task
        if task is None:
            bar.start()
            task = bar.add_task("render", total=total)
        bar.update(task, completed=done, total=total)

    t0 = time.monotonic()
    try:
        if zoo:
            from ..data.synthetic.lens_zoo import synthesize_zoo

            summary = synthesize_zoo(opts, zoo, progress)
        else:
            summary = synthesize(opts, progress)
    finally:
        bar.stop()
    seconds = time.monotonic() - t0
    summary["seconds"] = round(seconds, 3)
    threads = summary["threads"]  # fewer than asked where memory is short (limits.synth_threads)
    if as_json:
        print_json(summary)
        return
    from rich.table import Table

    if zoo:
        t = Table(title=f"lens zoo: {len(summary['lenses'])} lenses at {summary['size'][0]}x{summary['size'][1]}")
        for c in ("lens", "model", "horizontal FoV", "calibration"):
            t.add_column(c)
        for row in summary["lenses"]:
            t.add_row(row["name"], row["model"], f"{row['hfov_deg']:.1f} deg", row["calibration"])
        console().print(t)
        return

    cam = summary["camera"]
    t = Table(title=f"synthetic {summary['layout']} dataset", show_header=False)
    t.add_row("folder", summary["out"])
    t.add_row("camera", f"{cam['model']} {cam['width']}x{cam['height']}")
    if "rectified_camera" in summary:
        rc = summary["rectified_camera"]
        t.add_row("rectified", f"{rc['model']} {rc['width']}x{rc['height']} (_sync drives)")
    t.add_row("sequences x frames", f"{summary['sequences']} x {summary['frames']}")
    t.add_row("frames rendered", f"{summary['rendered']} in {seconds:.1f} s "
                                 f"({summary['rendered'] / max(seconds, 1e-9):.2f} frames/s, {threads} threads)")
    t.add_row(f"splits ({summary.get('split', 'eigen')})", ", ".join(f"{k} {v}" for k, v in summary["splits"].items()))
    console().print(t)


def resolve_size(size, camera: str) -> tuple[int, int] | None:
    """The render size for ``--size``: WxH, ``native`` (None: the calibration's own size) or ``half``."""
    text = str(size).strip().lower()
    if text == "native":
        return None
    if text == "half":
        from ..data.synthetic.writer import resolve_camera

        cam, _ = resolve_camera(camera)
        return max(1, round(cam.width / 2)), max(1, round(cam.height / 2))
    return parse_size(text)


def rate_column():
    """A column of frames per second so far (rich's own estimate of the task's speed), built when a bar is
    (rich.progress stays out of start-up)."""
    from rich.progress import ProgressColumn
    from rich.text import Text

    class Rate(ProgressColumn):
        def render(self, task) -> Text:
            return Text("- frames/s" if not task.speed else f"{task.speed:.2f} frames/s")

    return Rate()


def register(app: typer.Typer) -> None:
    """Add this module's commands to the root app."""
    app.command("synth")(synth)
