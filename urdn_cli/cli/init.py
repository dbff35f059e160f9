"""`urdn init [DIR]`: write (or update) the workspace file ``urdn.toml``.

Every command then takes its defaults from the nearest ``urdn.toml``; flags still override it. Keys
given are merged into an existing file; other keys and tables (``[lut]``, ``[train]``) are kept.
Everything is checked before anything is written: the data root must be a folder, the calibration
must read (with ``--camera`` when given), the size must be WxH.
"""

from __future__ import annotations

from pathlib import Path

import typer

from ..errors import UserError
from .common import console, handle_errors, parse_size, print_json


@handle_errors
def init_cmd(
    directory: Path = typer.Argument(Path("."), help="Workspace folder (created when missing)."),
    data: Path | None = typer.Option(None, "--data", help="Dataset root (KITTI raw or WoodScape layout)."),
    calib: Path | None = typer.Option(None, "--calib", help="Calibration file of the camera to train."),
    camera: str | None = typer.Option(None, "--camera", help="Camera id inside the calibration file."),
    size: str | None = typer.Option(None, "--size", help="Training size WxH, e.g. 608x224."),
    json_out: bool = typer.Option(False, "--json", help="Machine output on stdout."),
) -> None:
    """Write urdn.toml so that later commands need no repeated flags."""
    _init(directory, data, calib, camera, size, json_out)


@handle_errors
def _init(directory: Path, data: Path | None, calib: Path | None, camera: str | None,
          size: str | None, json_out: bool) -> None:
    from .. import workspace

    if directory.exists() and not directory.is_dir():
        raise UserError("is not a folder", directory)
    from ..fsutil import refuse_overwrite

    refuse_overwrite({"DIR/urdn.toml": directory / workspace.FILENAME}, {"--calib": calib})
    values: dict = {}
    if data is not None:
        if not data.is_dir():
            raise UserError("--data: no such folder", data)
        values["data"] = str(data.resolve())
    if size is not None:
        w, h = parse_size(size)
        values["size"] = f"{w}x{h}"
    if camera is not None and calib is None:
        existing = workspace.load(directory).get("workspace", {}) if directory.is_dir() else {}
        if not existing.get("calib"):
            raise UserError("--camera needs a calibration: pass --calib FILE as well")
        calib = Path(existing["calib"])
    if calib is not None:
        from ..calib import read_camera

        cam = read_camera(calib, camera=camera)
        values["calib"] = str(Path(calib).resolve())
        values["camera"] = camera
    else:
        cam = None
    directory.mkdir(parents=True, exist_ok=True)
    # a new calibration without --camera drops the old camera id (it belonged to the old file)
    remove = ("camera",) if calib is not None and camera is None else ()
    path = workspace.write(directory, values, remove=remove)
    settings = workspace.load(directory).get("workspace", {})
    if json_out:
        print_json({"path": str(path), "workspace": settings})
        return
    from rich.table import Table

    t = Table(title=f"{path}", show_header=False)
    t.add_column("key", style="bold")
    t.add_column("value")
    for k in ("data", "calib", "camera", "size", "luts"):
        if k in settings:
            t.add_row(k, str(settings[k]))
    if cam is not None:
        t.add_row("camera model", f"{cam.model} '{cam.name}' {cam.width}x{cam.height}")
    con = console()
    con.print(t)
    if "size" in settings and "calib" in settings:
        con.print("next: urdn lut bake  (calibration and size come from urdn.toml)")


def register(app: typer.Typer) -> None:
    """Add ``urdn init`` to the root app."""
    app.command("init")(init_cmd)
