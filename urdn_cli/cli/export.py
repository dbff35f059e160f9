"""``urdn export``: a trained depth network as TorchScript or ONNX, camera and size in the metadata."""

from __future__ import annotations

from pathlib import Path

import typer

from .common import console, handle_errors, print_json


@handle_errors
def _export(
    checkpoint: Path = typer.Argument(..., help="A urdn checkpoint: model.pt (or last.pt, epoch_NNN.pt).",
                                      show_default=False),
    fmt: str = typer.Option(..., "--format", help="torchscript | onnx (onnx needs `pip install 'urdn\\[onnx]'`)."),
    out: Path = typer.Option(..., "--out", help="The file to write (.pt / .onnx)."),
    verify: bool = typer.Option(True, "--verify/--no-verify",
                                help="Run the written file once against the PyTorch network."),
    as_json: bool = typer.Option(False, "--json", help="Print the metadata and the check as JSON on stdout."),
    camera_maps: str | None = typer.Option(None, "--camera-maps", help="A camera-conditioned checkpoint: input "
                                           "(the camera maps are a second input, camera_maps (B or 1, 5, N), "
                                           "any camera) or baked (one camera's maps are constants). (default: "
                                           "baked)"),
    calib: Path | None = typer.Option(None, "--calib", help="--camera-maps baked: the camera to bake, any "
                                      "calibration format (default: the checkpoint's own)."),
    camera_id: str | None = typer.Option(None, "--camera", help="Camera id inside --calib (KITTI 02, ...)."),
    luts: Path | None = typer.Option(None, "--luts", help="Folder of ray tables for --calib's maps, under "
                                     "training's content key (default: the workspace's luts folder, as urdn "
                                     "predict)."),
) -> None:
    """Write the depth network of CHECKPOINT: images (B, 3, H, W) RGB in [0, 1] at the training size ->
    metres (B, 1, H, W). The camera, size, output and depth range travel in the file's metadata."""
    from ..errors import CheckFailed
    from ..fsutil import refuse_overwrite
    from ..nets import export as E
    from ..nets.checkpoint import load_checkpoint

    E.require(fmt)  # before reading anything: a format that is not installed is one line
    refuse_overwrite({"--out": out}, {"CHECKPOINT": checkpoint, "--calib": calib})
    ckpt = load_checkpoint(checkpoint, "cpu")
    mode = E.camera_mode(ckpt, camera_maps, calib)  # before the calibration is read or anything written
    camera = None
    if calib is not None:
        from ..calib import read_camera

        camera = read_camera(calib, camera=camera_id)
    meta = E.export(ckpt, fmt, out, camera_maps=mode, camera=camera, luts=luts)
    check = None
    if verify and (fmt == "torchscript" or E._importable("onnxruntime")):
        import torch

        head, _, inputs = E.build_head(ckpt, mode, camera, luts)  # a fresh eager network
        args = inputs(2, seed=1)
        with torch.no_grad():
            ref = head(*args)
        got = E.run_exported(out, *args)
        rel = float(((got - ref).abs() / ref.abs().clamp(min=1e-6)).max())
        check = {"max_relative_difference": rel, "images": 2}
        if not rel < 1e-3:
            raise CheckFailed(f"{out}: the exported network differs from the checkpoint's by up to {rel:.2e} "
                              "(relative)")
    if as_json:
        print_json({"out": str(out), "format": fmt, "metadata": meta, "check": check})
        return
    W, H = meta["size"]
    maps = {None: "", "baked": ", its camera maps baked in", "input": ", camera maps as a second input"}[mode]
    line = f"wrote {out} ({fmt}, {W}x{H}, {meta['output']} in metres, camera {meta['camera'].get('model')}{maps})"
    if check is not None:
        line += f"; matches the checkpoint to {check['max_relative_difference']:.1e} (relative)"
    elif verify:
        line += "; not checked (onnxruntime is not installed)"
    console().print(line)


def register(app: typer.Typer) -> None:
    """Add ``urdn export``."""
    app.command("export")(_export)
