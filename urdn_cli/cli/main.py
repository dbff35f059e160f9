"""The ``urdn`` application. Start-up imports typer only: torch, cv2 and h5py load inside commands."""

from __future__ import annotations

import typer

from .. import __version__
from . import calib, demo, evaluate, export, init, lut, predict, synth, train

app = typer.Typer(
    name="urdn",
    help="Self-supervised, scale-aware monocular depth on raw distorted and fisheye cameras (UnRectDepthNet).",
    no_args_is_help=True,
    add_completion=False,
    pretty_exceptions_enable=False,
)


def _version(value: bool) -> None:
    if value:
        typer.echo(f"urdn {__version__}")
        raise typer.Exit()


@app.callback()
def _root(
    version: bool = typer.Option(False, "--version", callback=_version, is_eager=True, help="Print the version."),
) -> None:
    """urdn: calibrations, ray lookup tables, synthetic data, training, evaluation."""


for _module in (calib, lut, init, synth, train, evaluate, predict, export, demo):
    _module.register(app)


def main() -> None:
    app()
