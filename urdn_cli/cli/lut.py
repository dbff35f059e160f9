"""`urdn lut bake | info | check`: ray lookup tables (see ``urdn_cli.lut``).

Defaults: flags, then ``urdn.toml`` (``[workspace]`` calib, camera, size, luts; ``[lut]`` scales,
crop), then built-ins (4 scales, no crop, ``luts/<calibration name>_<W>x<H>.h5``). The camera id of
``urdn.toml`` is used only with the calibration file of ``urdn.toml``, never with one given by flag.
"""

from __future__ import annotations

from pathlib import Path

import typer

from ..errors import CheckFailed, UserError
from .common import console, handle_errors, parse_size, print_json, progress_bar

DEFAULT_SCALES = 4
NO_CALIB = ("no calibration: pass --calib FILE (and --camera ID for files with several cameras), "
            "or set one for this workspace with `urdn init --calib FILE`")


def parse_crop(text: str) -> tuple[int, int, int, int]:
    """``"X,Y,W,H"`` -> 4 ints (W, H > 0, X, Y >= 0); UserError naming --crop otherwise."""
    try:
        parts = tuple(int(p) for p in str(text).replace(" ", "").split(","))
    except ValueError:
        parts = ()
    if len(parts) != 4 or parts[0] < 0 or parts[1] < 0 or parts[2] <= 0 or parts[3] <= 0:
        raise UserError(f"--crop must be X,Y,W,H (integers, W and H > 0), got {text!r}")
    return parts  # type: ignore[return-value]


def resolve_bake_options(calib: Path | None, camera: str | None, size: str | None,
                         scales: int | None, crop: str | None) -> dict:
    """Apply the precedence flag > urdn.toml > built-in; UserError for what is missing or bad."""
    from .. import workspace

    r = workspace.resolve({"calib": calib, "camera": camera, "size": size, "scales": scales, "crop": crop}, "lut",
                          {"scales": DEFAULT_SCALES}, shared=("calib", "camera", "size"), paired={"camera": "calib"})
    calib, camera, size_text, scales = r["calib"], r["camera"], r["size"], r["scales"]
    if calib is None:
        raise UserError(NO_CALIB)
    if size_text is None:
        raise UserError("no size: pass --size WxH (e.g. 608x224) or set one with `urdn init --size WxH`")
    wh = parse_size(str(size_text), "--size" if r["_from"]["size"] == "flag" else "size in urdn.toml")
    if r["_from"]["scales"] == "urdn.toml" and (not isinstance(scales, int) or isinstance(scales, bool) or scales < 1):
        raise UserError(f"[lut] scales must be a positive integer, got {scales!r}", workspace.find())
    crop_text = r["crop"]
    if isinstance(crop_text, list):  # crop = [x, y, w, h] in urdn.toml
        crop_text = ",".join(str(c) for c in crop_text)
    crop_t = parse_crop(crop_text) if crop_text is not None else None
    return {"calib": Path(calib), "camera": camera, "size": wh, "scales": int(scales), "crop": crop_t}


def scale_table(title: str, infos: list) -> object:
    """A rich table of ``ScaleInfo`` rows."""
    from rich.table import Table

    t = Table(title=title)
    for col in ("scale", "size", "valid", "max incidence", "round trip max"):
        t.add_column(col, justify="right")
    for i in infos:
        t.add_row(str(i.scale), f"{i.size[0]}x{i.size[1]}", f"{100 * i.valid_fraction:.2f} %",
                  f"{i.max_incidence_deg:.3f}°", f"{i.roundtrip_max_px:.2e} px")
    return t


@handle_errors
def bake_cmd(
    calib: Path | None = typer.Option(None, "--calib", help="Calibration file (default: urdn.toml)."),
    camera: str | None = typer.Option(None, "--camera", help="Camera id inside the calibration file."),
    size: str | None = typer.Option(None, "--size", help="Training size WxH, e.g. 608x224 (default: urdn.toml)."),
    scales: int | None = typer.Option(None, "--scales",
                                        help="Number of scales (default 4); W, H must divide by 2^(N-1)."),
    crop: str | None = typer.Option(None, "--crop", help="X,Y,W,H window of the calibration's image, before resizing."),
    out: Path | None = typer.Option(None, "--out", help="Output .h5 (default luts/<calibration name>_<W>x<H>.h5)."),
    force: bool = typer.Option(False, "--force", help="Overwrite an existing table."),
    json_out: bool = typer.Option(False, "--json", help="Machine output on stdout."),
) -> None:
    """Bake the unit ray of every pixel centre at every scale into an HDF5 table."""
    _bake(calib, camera, size, scales, crop, out, force, json_out)


@handle_errors
def _bake(calib, camera, size, scales, crop, out, force, json_out) -> None:
    from .. import lut, workspace
    from ..calib import read_camera

    opts = resolve_bake_options(calib, camera, size, scales, crop)
    if opts["scales"] < 1:
        raise UserError(f"--scales must be at least 1, got {opts['scales']}")
    w, h = opts["size"]
    most = min(w, h).bit_length()  # each scale halves the size: the coarsest must keep 1 px a side
    if opts["scales"] > most:
        raise UserError(f"--scales must be at most {most} for {w}x{h} (each scale halves the size, down to "
                        f"1 px a side), got {opts['scales']}")
    problem = lut.divisibility_problem(opts["size"], opts["scales"])
    if problem is not None:
        raise UserError(f"--size: {problem}")
    from ..limits import bake_memory, check_memory, check_table_size

    check_table_size(opts["size"], "--size")
    check_memory(bake_memory(opts["size"]), f"--size {opts['size'][0]}x{opts['size'][1]}: baking")
    cam = read_camera(opts["calib"], camera=opts["camera"])
    if opts["crop"] is not None:
        try:
            cam.cropped(*opts["crop"])
        except ValueError as e:
            raise UserError(f"--crop: {e}", opts["calib"]) from None
    path = Path(out) if out is not None else lut.default_path(cam, opts["size"], workspace.luts_folder())
    from ..fsutil import refuse_overwrite
    from ..locking import exclusive

    refuse_overwrite({"--out": path}, {"--calib": opts["calib"]})

    with exclusive(path, "table"):  # one writer per table file: a second bake exits 2 naming the first
        table, seconds = _bake_locked(path, cam, opts, force)
    infos = table.table()
    if json_out:
        print_json({"path": str(path), "calibration": str(opts["calib"]), "camera": cam.name,
                    "model": cam.model, "size": list(table.size), "crop": table.crop,
                    "num_scales": table.num_scales, "seconds": seconds,
                    "scales": [i.to_dict() for i in infos]})
        return
    con = console()
    con.print(scale_table(f"{path} ({cam.model} '{cam.name}', {seconds:.2f} s)", infos))


def _bake_locked(path: Path, cam, opts: dict, force: bool):
    import time

    from .. import lut

    if path.exists() and not force:
        raise UserError("already exists; pass --force to overwrite", path)
    if path.exists() and path.is_dir():
        raise UserError("is a folder, not a file", path)

    from rich.progress import BarColumn, TextColumn, TimeElapsedColumn

    t0 = time.perf_counter()
    columns = (TextColumn("baking {task.description}"), BarColumn(),
               TextColumn("{task.completed}/{task.total} scales"), TimeElapsedColumn())
    with progress_bar(*columns, console=console(stderr=True), transient=True) as bar:
        task = bar.add_task(path.name, total=opts["scales"])
        table = lut.bake(cam, opts["size"], opts["scales"], crop=opts["crop"],
                         progress=lambda done, total: bar.update(task, completed=done))
        try:
            lut.save(table, path)
        except OSError as e:
            raise UserError(_write_problem(e, "table"), path) from None
    return table, time.perf_counter() - t0


def _write_problem(e: OSError, what: str) -> str:
    """``cannot write <what>: <cause>`` of a failed write (``fsutil.write_failure``'s cause, said once)."""
    text = str(e.strerror or e)
    return text.replace("cannot write", f"cannot write {what}", 1) if text.startswith("cannot write") else \
        f"cannot write {what}: {text}"


@handle_errors
def info_cmd(
    path: Path = typer.Argument(..., help="A table written by `urdn lut bake`."),
    json_out: bool = typer.Option(False, "--json", help="Machine output on stdout."),
    plot: Path | None = typer.Option(None, "--plot", help="Write a PNG of scale 0's incidence angles."),
) -> None:
    """Describe a table: its attributes and the per-scale table."""
    _info(path, json_out, plot)


@handle_errors
def _info(path: Path, json_out: bool, plot: Path | None = None) -> None:
    from ..fsutil import refuse_overwrite
    from ..lut.store import from_raw, read, sha_ok

    refuse_overwrite({"--plot": plot}, {"TABLE": path})
    raw = read(path)
    table = from_raw(raw, verify_sha=False)
    calib = table.calibration
    attrs = {
        "path": str(path), "format": raw.attrs["format"], "model": raw.attrs["model"],
        "calibration_name": calib.name, "calibration_size": [calib.width, calib.height],
        "calibration_sha256": raw.attrs["calibration_sha256"], "sha256_ok": sha_ok(raw),
        "crop": table.crop, "size": list(table.size), "num_scales": table.num_scales,
        "urdn_version": raw.attrs["urdn_version"], "params": table.camera.params,
    }
    infos = table.table()
    if plot is not None:
        from ..lut.plot import plot_incidence

        try:
            attrs["plot"] = str(plot_incidence(table, plot))
        except OSError as e:
            raise UserError(_write_problem(e, "plot"), plot) from None
    if json_out:
        print_json({**attrs, "scales": [i.to_dict() for i in infos]})
        return
    from rich.table import Table

    t = Table(show_header=False, title=str(path))
    t.add_column("key", style="bold")
    t.add_column("value")
    for k, v in attrs.items():
        if k in ("path",):
            continue
        if k == "params":
            v = "  ".join(f"{n}={x:.10g}" for n, x in v.items())
        elif isinstance(v, list):
            v = "x".join(str(x) for x in v) if k.endswith("size") else ",".join(str(x) for x in v)
        elif k == "sha256_ok":
            v = "yes" if v else "NO: the embedded calibration was modified"
        t.add_row(k, str(v))
    con = console()
    con.print(t)
    con.print(scale_table("scales", infos))


@handle_errors
def check_cmd(
    path: Path = typer.Argument(..., help="A table written by `urdn lut bake`."),
    calib: Path | None = typer.Option(None, "--calib",
                                      help="Check against this calibration instead of the embedded one."),
    camera: str | None = typer.Option(None, "--camera", help="Camera id inside --calib."),
    json_out: bool = typer.Option(False, "--json", help="Machine output on stdout."),
) -> None:
    """Recompute a table and verify it: sha, ray norms, round trip, calibration. Exit 1 when anything is off."""
    _check(path, calib, camera, json_out)


@handle_errors
def _check(path: Path, calib: Path | None, camera: str | None, json_out: bool) -> None:
    from .. import lut
    from ..calib import read_camera

    given = read_camera(calib, camera=camera) if calib is not None else None
    report = lut.check(path, given)
    if json_out:
        print_json(report.to_dict())
    else:
        from rich.table import Table

        t = Table(title=f"{path}: {'ok' if report.ok else 'FAILED'}")
        for col in ("check", "result", "detail"):
            t.add_column(col)
        for c in report.checks:
            t.add_row(c.name, "ok" if c.ok else "[bold red]FAIL[/]", c.detail)
        console().print(t)
    if not report.ok:
        names = ", ".join(c.name for c in report.failures)
        raise CheckFailed(f"{path}: check failed: {names}")


def register(app: typer.Typer) -> None:
    """Add ``urdn lut`` to the root app."""
    sub = typer.Typer(help="Ray lookup tables: bake, describe, verify.", no_args_is_help=True)
    sub.command("bake")(bake_cmd)
    sub.command("info")(info_cmd)
    sub.command("check")(check_cmd)
    app.add_typer(sub, name="lut")
