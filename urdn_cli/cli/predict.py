"""``urdn predict``: run a checkpoint's depth network on raw frames; write metres (.npy) and a colour map (.png)."""

from __future__ import annotations

from pathlib import Path

import typer

from .common import console, handle_errors, print_json


@handle_errors
def _predict(
    inputs: list[Path] = typer.Argument(..., help="Images, or folders of images.", show_default=False),
    checkpoint: Path = typer.Option(..., "--checkpoint", help="A urdn training checkpoint (.pt)."),
    out: Path = typer.Option(Path("predictions"), "--out", help="Output folder."),
    calib: Path | None = typer.Option(None, "--calib", help="The images' calibration (default: calib in "
                                      "urdn.toml): warns how far it is from the training camera."),
    camera_id: str | None = typer.Option(None, "--camera", help="Camera id inside --calib (KITTI 02, ...)."),
    batch: int = typer.Option(4, "--batch", min=1, help="Images per forward pass."),
    device: str = typer.Option("cpu", "--device", help="cpu, cuda, cuda:1, ..."),
    max_px: float = typer.Option(0.5, "--warn-px", help="Warn when the calibration moves pixels more than this."),
    as_json: bool = typer.Option(False, "--json", help="Print what was written as JSON on stdout."),
) -> None:
    """Predict metric depth (distance for fisheye models) on raw frames at the checkpoint's training size."""
    from .. import workspace
    from ..errors import UserError
    from ..evaluate import predict as P
    from ..nets import load_predictor

    images = P.collect_images(inputs)
    r = workspace.resolve({"calib": calib, "camera": camera_id}, "predict", shared=("calib", "camera"),
                          paired={"camera": "calib"})
    calib, camera_id = r["calib"], r["camera"]
    from ..fsutil import refuse_overwrite

    refuse_overwrite([("--out", q) for p in images for q in P.output_paths(p, out)],
                     [*(("IMAGE", p) for p in images), ("--checkpoint", checkpoint), ("--calib", calib)])
    if device.startswith("cuda"):
        import torch

        if not torch.cuda.is_available():
            raise UserError(f"--device {device}: CUDA is not available on this machine")
    pred = load_predictor(checkpoint, device=device)
    warnings = []
    diff = None
    if calib is not None:
        from ..calib import read_camera

        diff, warning = P.calibration_warning(pred.camera, read_camera(calib, camera=camera_id), calib, max_px)
        warnings += [warning] if warning else []
    for w in warnings:
        typer.echo(f"warning: {w}", err=True)
    from rich.progress import Progress

    with Progress(console=console(stderr=True), transient=True, disable=len(images) < 2) as bar:
        task = bar.add_task("predicting", total=len(images))
        written = P.predict_images(pred, images, out, batch, advance=lambda n: bar.advance(task, n))
    if as_json:
        print_json({"checkpoint": str(checkpoint), "size": list(pred.size), "output": pred.output,
                    "calibration_difference": diff, "warnings": warnings, "files": written})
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


def register(app: typer.Typer) -> None:
    """Add ``urdn predict``."""
    app.command("predict")(_predict)
