"""`urdn calib show | convert | fit`: calibration files in every format, conversion between models.

The library is ``urdn_cli.calib`` (readers/writers, ``fit.convert``, ``fit.fit_points``); this module
parses options, calls it, and prints (rich tables by default, ``--json`` on stdout).
"""

from __future__ import annotations

import math
from pathlib import Path

import typer

from ..errors import UserError
from ..strictjson import jsonable
from .common import console, handle_errors, parse_size, print_json


def _model(name: str) -> str:
    from ..cameras import canonical

    try:
        return canonical(name)
    except ValueError as e:
        raise UserError(f"--to/--model: {e}") from None


def _out_folder(path: Path | None, what: str) -> None:
    """UserError (exit 2) when ``path``'s folder does not exist: urdn never creates it silently."""
    if path is not None and not path.parent.is_dir():
        raise UserError(f"{what} {path}: the folder {path.parent} does not exist")


def escape(text: str) -> str:
    """``text`` with rich markup escaped: file paths and camera names are printed, never interpreted."""
    from rich.markup import escape as esc

    return esc(str(text))


def _size(size: str | None) -> tuple[int, int] | None:
    return parse_size(size) if size is not None else None


def describe(camera) -> dict:
    """What ``show`` prints: model, params, size, fields of view, max incidence angle, source."""
    from ..calib.plot import max_incidence

    fov = camera.fov_deg()
    inc = max_incidence(camera)
    return {
        "name": camera.name, "model": camera.model, "width": camera.width, "height": camera.height,
        "params": dict(camera.params),
        "hfov_deg": fov["horizontal"], "vfov_deg": fov["vertical"], "dfov_deg": fov["diagonal"],  # NaN: none
        "max_incidence_deg": math.degrees(inc) if math.isfinite(inc) else None,
        "model_max_theta_deg": math.degrees(camera.max_theta),
        "extrinsics": camera.extrinsics, "source": camera.source, "fit": camera.fit,
    }


def _num(x) -> str:
    if x is None or (isinstance(x, float) and not math.isfinite(x)):
        return "—"
    return f"{x:.10g}" if isinstance(x, float) else str(x)


def _print_camera(d: dict, title: str) -> None:
    from rich.table import Table

    t = Table(title=escape(title), show_header=False)
    t.add_column("key", style="bold")
    t.add_column("value")
    t.add_row("model", d["model"])
    t.add_row("size", f"{d['width']}x{d['height']}")
    for k, v in d["params"].items():
        t.add_row(f"  {k}", _num(v))
    t.add_row("fov h / v / diag", " / ".join(
        "—" if v is None or not math.isfinite(v) else f"{v:.2f}°" for v in (d["hfov_deg"], d["vfov_deg"],
                                                                          d["dfov_deg"])))
    t.add_row("max incidence (image)", "—" if d["max_incidence_deg"] is None else f"{d['max_incidence_deg']:.2f}°")
    t.add_row("model domain", f"θ < {d['model_max_theta_deg']:.2f}°")
    if d.get("extrinsics"):
        t.add_row("extrinsic", escape(f"T_ref_from_cam, reference {d['extrinsics'].get('reference')}"))
    if d.get("source"):
        s = d["source"]
        cam = f", camera {s['camera']}" if s.get("camera") else ""
        t.add_row("source", escape(f"{s.get('file')} ({s.get('format')}{cam})"))
    if d.get("fit"):
        f = d["fit"]
        t.add_row("fit", escape(f"from {f.get('source_model')}: rms {_num(f.get('rms_px'))} px, max "
                                f"{_num(f.get('max_px'))} px, coverage {_num(f.get('coverage'))}"))
    console().print(t)


@handle_errors
def show_cmd(
    file: Path = typer.Argument(..., help="Calibration file (any supported format)."),
    camera: str | None = typer.Option(None, "--camera", help="Camera id (KITTI 00..03, Kalibr cam0, Basalt 0, ...)."),
    fmt: str | None = typer.Option(None, "--format", help="Force the input format."),
    rectified: bool = typer.Option(False, "--rectified", help="KITTI: the rectified pinhole camera."),
    size: str | None = typer.Option(None, "--size", help="Image size WxH, for a file that holds none "
                                    "(older ORB-SLAM settings)."),
    json_out: bool = typer.Option(False, "--json", help="Machine output on stdout (strict JSON: null, never NaN)."),
) -> None:
    """Model, parameters, size, fields of view, maximum incidence angle and provenance of a camera."""
    from ..calib import read_camera

    cam = read_camera(file, camera=camera, fmt=fmt, rectified=rectified, size=_size(size))
    d = describe(cam)
    if json_out:
        print_json(jsonable(d))
    else:
        _print_camera(d, f"{file}")


def _report_table(rep: dict, title: str):
    from rich.table import Table

    t = Table(title=title, caption="rms / p99 / max over a uniform pixel grid; border max over the image "
              "border at 4x the grid density" + ("; origin: against the model the source was converted from"
                                                   if rep.get("origin_model") else ""))
    cols = ["target", "rms_px", "p99_px", "max_px", "border_max_px", "coverage", "points"]
    if rep.get("origin_model"):
        cols[5:5] = ["origin rms_px", "origin max_px"]
    for c in cols:
        t.add_column(c, justify="right")
    row = [rep["model"], _num4(rep["rms_px"]), _num4(rep["p99_px"]), _num4(rep["max_px"]),
           _num4(rep.get("border_max_px")), f"{100 * rep['coverage']:.2f} %", str(rep["n_points"])]
    if rep.get("origin_model"):
        row[5:5] = [_num4(rep.get("origin_rms_px")), _num4(rep.get("origin_max_px"))]
    t.add_row(*row)
    return t


def _num4(x) -> str:
    return "—" if x is None or (isinstance(x, float) and not math.isfinite(x)) else f"{x:.4g}"


def _emit(camera, out: Path | None, fmt: str | None) -> tuple[str | None, str]:
    """Render ``camera`` (raises before anything is written); returns (text to print or None, format)."""
    from ..calib import render_camera
    from ..calib.formats import format_for_path

    f = fmt or (format_for_path(out, camera) if out is not None else "native")
    return render_camera(camera, f), f


@handle_errors
def convert_cmd(
    file: Path = typer.Argument(..., help="Calibration file (any supported format)."),
    to: str | None = typer.Option(None, "--to", help="Target lens model (e.g. double_sphere, kb4, ucm)."),
    camera: str | None = typer.Option(None, "--camera", help="Camera id inside the file."),
    out: Path | None = typer.Option(None, "--out", help="Write the result here (format from --format or the name)."),
    fmt: str | None = typer.Option(None, "--format", help="Output format: native, kitti, woodscape, opencv-yaml, "
                                   "opencv-xml, kalibr, basalt, colmap, ros, camodocal."),
    in_fmt: str | None = typer.Option(None, "--from-format", help="Force the input format."),
    plot: Path | None = typer.Option(None, "--plot", help="PNG: r(θ) of source and target, residual heat map."),
    rectified: bool = typer.Option(False, "--rectified", help="KITTI: start from the rectified pinhole camera."),
    size: str | None = typer.Option(None, "--size", help="Image size WxH, for a file that holds none."),
    grid: int = typer.Option(100, "--grid", min=8, help="Grid columns over the image (rows follow the aspect)."),
    max_angle: float | None = typer.Option(None, "--max-angle", help="Fit only rays within this many degrees "
                                           "of the optical axis (coverage reports what is given up)."),
    json_out: bool = typer.Option(False, "--json", help="Machine output on stdout."),
) -> None:
    """Fit another lens model to a calibration over its whole image, or change its file format."""
    from ..calib import read_camera
    from ..calib.fit import convert

    if to is None and fmt is None and out is None:
        raise UserError("nothing to do: give --to MODEL and/or --format FMT (and --out FILE)")
    if max_angle is not None and not (math.isfinite(max_angle) and 0 < max_angle <= 180):
        raise UserError(f"--max-angle must be in (0, 180] degrees, got {max_angle:g}")
    _out_folder(out, "--out")
    _out_folder(plot, "--plot")
    from ..fsutil import refuse_overwrite

    refuse_overwrite({"--out": out, "--plot": plot}, {"FILE": file})
    model = _model(to) if to is not None else None
    out_fmt = fmt
    if out_fmt is not None and model is not None:
        from ..calib.formats import check_model

        check_model(out_fmt, model)  # an unknown format, or one that cannot hold the model: before reading
    src = read_camera(file, camera=camera, fmt=in_fmt, rectified=rectified, size=_size(size))
    model = model or src.model
    if out_fmt is None and out is not None:
        from ..calib.formats import format_for_path

        out_fmt = format_for_path(out, model)
    if out_fmt is not None:
        from ..calib.formats import check_model

        check_model(out_fmt, model)  # an unknown format, or one that cannot hold the model: before fitting
    try:
        if model == src.model:
            result = convert(src, model, nx=grid, max_angle_deg=max_angle)
        else:
            with console(stderr=True).status(f"fitting {model} to {src.model} ({grid}-column grid)…"):
                result = convert(src, model, nx=grid, max_angle_deg=max_angle)
    except ValueError as e:
        raise UserError(f"{file}: cannot fit {model}: {e}") from None
    cam = result.camera
    text, used = _emit(cam, out, out_fmt)
    rep = {"source": str(file), "source_model": src.model, **result.report(), "format": used,
           "out": str(out) if out else None, "plot": str(plot) if plot else None,
           "params": dict(cam.params),
           "residuals_over": {"rms_px": "uniform pixel grid", "p99_px": "uniform pixel grid",
                              "max_px": "uniform pixel grid", "border_max_px": "image border (4x grid density)"}}
    if plot is not None:
        from ..calib.plot import plot_conversion

        plot_conversion(src, cam, plot, rep)
    _finish(rep, f"{src.model} → {model}  ({file})", text, out,
            f"wrote {out} ({used})" + (f", plot {plot}" if plot else ""), json_out)


@handle_errors
def fit_cmd(
    points: Path = typer.Option(..., "--points", help="CSV with a header naming u, v, x, y, z."),
    model: str = typer.Option(..., "--model", help="Lens model to fit."),
    size: str = typer.Option(..., "--size", help="Image size WxH."),
    out: Path | None = typer.Option(None, "--out", help="Write the fitted camera here."),
    fmt: str | None = typer.Option(None, "--format", help="Output format (default from the file name)."),
    loss: str = typer.Option("soft_l1", "--loss", help="Robust loss: soft_l1, huber, cauchy, arctan or linear."),
    json_out: bool = typer.Option(False, "--json", help="Machine output on stdout."),
) -> None:
    """Fit a lens model to pixel ↔ 3-D point (or ray) correspondences with a robust loss."""
    from ..calib.fit import fit_points, read_points

    if loss not in ("soft_l1", "huber", "cauchy", "arctan", "linear"):
        raise UserError(f"--loss must be soft_l1, huber, cauchy, arctan or linear, got {loss!r}")
    m = _model(model)
    wh = parse_size(size)
    _out_folder(out, "--out")
    from ..fsutil import refuse_overwrite

    refuse_overwrite({"--out": out}, {"--points": points})
    if fmt is not None or out is not None:
        from ..calib.formats import check_model, format_for_path

        check_model(fmt or format_for_path(out, m), m)
    uv, rays = read_points(points)
    try:
        with console(stderr=True).status(f"fitting {m} to {len(uv)} correspondences…"):
            result = fit_points(uv, rays, m, wh, loss=loss)
    except ValueError as e:
        raise UserError(f"{points}: cannot fit {m}: {e}") from None
    text, used = _emit(result.camera, out, fmt)
    rep = {"points": str(points), **result.report(), "loss": loss, "format": used,
           "out": str(out) if out else None, "params": dict(result.camera.params)}
    rep.pop("border_max_px", None)  # correspondences have no image border
    _finish(rep, f"{m} fitted to {points}", text, out, f"wrote {out} ({used})", json_out)


def _finish(rep: dict, title: str, text: str, out: Path | None, wrote: str, json_out: bool) -> None:
    """Write the camera's file text to ``out`` (atomically), then the report: ``--json`` on stdout, or
    the table and either the file text (no ``--out``) or the ``wrote`` line."""
    if out is not None:
        from ..fsutil import write_text_atomic

        write_text_atomic(out, text)
    if json_out:
        print_json(jsonable(rep))
        return
    con = console()
    con.print(_report_table(rep, escape(title)))
    if out is None:
        typer.echo(text, nl=False)
    else:
        con.print(escape(wrote))


def register(app: typer.Typer) -> None:
    """Add ``urdn calib`` to the root app."""
    sub = typer.Typer(help="Calibration files: show, convert between formats and lens models, fit.",
                      no_args_is_help=True)
    sub.command("show")(show_cmd)
    sub.command("convert")(convert_cmd)
    sub.command("fit")(fit_cmd)
    app.add_typer(sub, name="calib")
