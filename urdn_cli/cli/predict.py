"""``urdn predict``: run a checkpoint's depth network on raw frames; write metres (.npy) and a colour map (.png)."""

from __future__ import annotations

from pathlib import Path

import typer

from .common import console, handle_errors, print_json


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
    import numpy as np

    from .. import workspace
    from ..errors import UserError
    from ..evaluate import predict as P
    from ..evaluate.pipeline import images_to_batch, read_image
    from ..fsutil import atomic_path
    from ..nets import load_predictor

    images = P.collect_images(inputs)
    calib = workspace.default("calib", calib)
    camera_id = workspace.default("camera", camera_id) if calib is not None else camera_id
    if device.startswith("cuda"):
        import torch

        if not torch.cuda.is_available():
            raise UserError(f"--device {device}: CUDA is not available on this machine")
    pred = load_predictor(checkpoint, device=device)
    err = console(stderr=True)
    warnings = []
    diff = None
    if calib is not None:
        from ..calib import read_camera

        diff = P.camera_difference(pred.camera, read_camera(calib, camera=camera_id))
        if diff["max_px"] > max_px or not diff["same_model"] or diff["invalid_fraction"] > 0.01:
            fr = f", focal ratio {diff['focal_ratio']:.4f}" if diff["focal_ratio"] is not None else ""
            model = "" if diff["same_model"] else f", model differs ({pred.camera.model} in training)"
            warnings.append(
                f"{calib} differs from the training camera: up to {diff['max_px']:.2f} px (mean "
                f"{diff['mean_px']:.2f} px) at {pred.size[0]}x{pred.size[1]}{fr}{model}")
    for w in warnings:
        typer.echo(f"warning: {w}", err=True)
    out.mkdir(parents=True, exist_ok=True)
    written = []
    from rich.progress import Progress

    with Progress(console=err, transient=True, disable=len(images) < 2) as bar:
        task = bar.add_task("predicting", total=len(images))
        for s in range(0, len(images), batch):
            chunk = images[s:s + batch]
            imgs = [read_image(p) for p in chunk]
            x = images_to_batch(imgs, pred.size)
            metres = pred(x)[:, 0].cpu().numpy().astype(np.float32)
            for p, m in zip(chunk, metres, strict=True):
                npy, png = out / f"{p.stem}_depth.npy", out / f"{p.stem}_depth.png"
                with atomic_path(npy, suffix=".npy") as tmp:
                    np.save(tmp, m)
                import cv2

                ok, buf = cv2.imencode(".png", P.colorize(m))
                with atomic_path(png, suffix=".png") as tmp:
                    tmp.write_bytes(buf.tobytes())
                written.append({"image": str(p), "npy": str(npy), "png": str(png), "output": pred.output,
                                "min": float(m.min()), "median": float(np.median(m)), "max": float(m.max())})
            bar.advance(task, len(chunk))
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
    app.command("predict")(handle_errors(_predict))
