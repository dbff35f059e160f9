"""Running a trained depth network on image files (``urdn predict``), and comparing a calibration
with the camera a checkpoint was trained on."""

from __future__ import annotations

from collections.abc import Callable, Iterable
from pathlib import Path

import numpy as np

from ..errors import UserError

IMAGE_SUFFIXES = (".png", ".jpg", ".jpeg", ".bmp", ".tif", ".tiff", ".ppm", ".pgm")


def collect_images(inputs: Iterable[str | Path]) -> list[Path]:
    """Image files named directly, or found (sorted, not recursive) in folders. UserError when a path
    is missing, a file is not an image, or nothing is found; also when two outputs would collide."""
    out: list[Path] = []
    for p in map(Path, inputs):
        if p.is_dir():
            found = sorted(q for q in p.iterdir() if q.is_file() and q.suffix.lower() in IMAGE_SUFFIXES)
            if not found:
                raise UserError("folder holds no image (png, jpg, ...)", p)
            out.extend(found)
        elif p.is_file():
            if p.suffix.lower() not in IMAGE_SUFFIXES:
                raise UserError(f"not an image file (expected one of {', '.join(IMAGE_SUFFIXES)})", p)
            out.append(p)
        elif p.exists():  # a FIFO, a device: refused by name, never opened
            from ..inputs import regular_file

            regular_file(p, "image file")
        else:
            raise UserError("no such file or folder", p)
    if not out:
        raise UserError("no input images given")
    seen: dict[str, Path] = {}
    for p in out:
        if p.stem in seen and seen[p.stem] != p:
            raise UserError(f"two inputs share the name {p.stem!r} ({seen[p.stem]}); their outputs would collide", p)
        seen[p.stem] = p
    return out


def camera_difference(trained, given, step: int = 4) -> dict:
    """How far ``given`` (any size; compared at the training size) is from ``trained``.

    Every ``step``-th pixel of the training image is unprojected with ``trained`` and projected with
    ``given``: ``max_px`` / ``mean_px`` are the displacements (pixels at the training size) over the
    pixels valid in both, ``invalid_fraction`` the share of pixels one camera cannot map,
    ``max_ray_angle_deg`` / ``mean_ray_angle_deg`` the angles between the two cameras' rays of the same
    pixels (comparable across models, unlike a ratio of their parameters), ``focal_ratio`` given/trained
    of fx (same model only, else None), ``same_model``.
    """
    g = given.scaled(trained.width, trained.height) if (given.width, given.height) != (
        trained.width, trained.height) else given
    uv = trained.pixel_grid()[::step, ::step].reshape(-1, 2)
    rays, ok1 = trained.unproject(uv)
    uv2, ok2 = g.project(rays)
    ok = ok1 & ok2
    d = np.linalg.norm(uv2 - uv, axis=-1)[ok]
    # the same pixels' rays through each camera: an angle means the same for any two models
    r2, ok3 = g.unproject(uv)
    both = ok1 & ok3
    cos = np.clip(np.sum(rays[both] * r2[both], axis=-1) / np.maximum(
        np.linalg.norm(rays[both], axis=-1) * np.linalg.norm(r2[both], axis=-1), 1e-12), -1.0, 1.0)
    ang = np.degrees(np.arccos(cos))
    # a focal ratio compares like with like: fx of two models that both have one, in the same model
    key = "fx" if "fx" in trained.params and "fx" in g.params and trained.model == g.model else None
    ratio = (g.params[key] / trained.params[key]) if key and trained.params[key] else None
    return {
        "max_ray_angle_deg": float(ang.max()) if ang.size else float("inf"),
        "mean_ray_angle_deg": float(ang.mean()) if ang.size else float("inf"),
        "max_px": float(d.max()) if d.size else float("inf"),
        "mean_px": float(d.mean()) if d.size else float("inf"),
        "invalid_fraction": float(1.0 - ok.mean()),
        "focal_ratio": None if ratio is None else float(ratio),
        "same_model": trained.model == g.model,
        "size": [trained.width, trained.height],
    }


def colorize(metres: np.ndarray) -> np.ndarray:
    """(H, W) metres -> (H, W, 3) uint8 BGR: magma of inverse depth, the 95th percentile as white
    (Monodepth2's visualisation); 0 stays black."""
    import matplotlib

    m = np.asarray(metres, np.float64)
    inv = np.where(m > 0, 1.0 / np.maximum(m, 1e-6), 0.0)
    top = np.percentile(inv[inv > 0], 95) if (inv > 0).any() else 1.0
    rgba = matplotlib.colormaps["magma"](np.clip(inv / max(top, 1e-12), 0, 1))
    rgb = (rgba[..., :3] * 255).round().astype(np.uint8)
    return rgb[..., ::-1].copy()


def calibration_warning(trained, given, where, max_px: float = 0.5) -> tuple[dict, str | None]:
    """(``camera_difference(trained, given)``, a one-line warning or None): warns when ``given`` (the
    images' calibration, read from ``where``) moves pixels by more than ``max_px`` at the training
    size, is another model, or leaves over 1 % of the pixels unmapped."""
    diff = camera_difference(trained, given)
    if diff["max_px"] <= max_px and diff["same_model"] and diff["invalid_fraction"] <= 0.01:
        return diff, None
    fr = f", focal ratio {diff['focal_ratio']:.4f}" if diff["focal_ratio"] is not None else ""
    model = "" if diff["same_model"] else f", model differs ({trained.model} in training)"
    return diff, (f"{where} differs from the training camera: up to {diff['max_px']:.2f} px (mean "
                  f"{diff['mean_px']:.2f} px) at {trained.width}x{trained.height}, rays up to "
                  f"{diff['max_ray_angle_deg']:.2f}° apart{fr}{model}")


def output_paths(image: Path, out: Path) -> tuple[Path, Path]:
    """(``out/<stem>_depth.npy``, ``out/<stem>_depth.png``): what ``predict_images`` writes for ``image``."""
    return out / f"{image.stem}_depth.npy", out / f"{image.stem}_depth.png"


def checkpoint_crop(predictor) -> str:
    """The ``data.crop`` the checkpoint of ``predictor`` trained with (``"default"`` when it does not say)."""
    cfg = getattr(predictor.checkpoint, "config", None) or {}
    data = cfg.get("data") if isinstance(cfg, dict) else None
    crop = data.get("crop") if isinstance(data, dict) else None
    return str(crop) if crop else "default"


def prediction_crops(images: list[Path], spec: str) -> list[tuple[int, int, int, int] | None]:
    """Per image, the car-body crop (x0, y0, width, height) of ``data.crop`` ``spec`` for its car and
    camera when its name is a WoodScape release id (``00012_FV.png``, ``00012_FV_prev.png``; the box
    scaled to the image's size, ``data/crops.py``), else None. UserError when a box lies outside its image."""
    from ..data import crops as C
    from ..data.layouts.woodscape import parse_image_name
    from ..images import image_size

    crops = C.parse_crops(spec)
    out = []
    for p in images:
        named = parse_image_name(Path(p).stem)
        if crops is None or named is None:
            out.append(None)
            continue
        size = image_size(p)  # the header only (bounded, no pixel decoded)
        try:
            out.append(C.box_for(crops, named[0], named[1], size))
        except ValueError as e:
            raise UserError(str(e), p) from None
    return out


def predict_images(predictor, images: list[Path], out: Path, batch: int = 4,
                   advance: Callable[[int], None] | None = None,
                   boxes: list[tuple[int, int, int, int] | None] | None = None,
                   cameras: list | None = None) -> list[dict]:
    """Run ``predictor`` (``nets.load_predictor``) on image files, ``batch`` at a time, and write
    ``out/<stem>_depth.npy`` (metres ``(H, W)`` float32 at the training size) and a colour map
    ``out/<stem>_depth.png`` for each (``output_paths``). ``advance(n)`` after every batch. ``boxes``: per
    image, the window (x0, y0, width, height) cut out before resizing (``prediction_crops``), or None.
    ``cameras``: per image, the camera maps ``[(1, C, h, w)]`` a camera-conditioned predictor runs it
    with (``nets/deploy.ServedCameras.maps``, per image), or None (its own camera's). Returns one record per
    image: image, npy, png, output (depth or distance), min, median, max (metres), crop (the box, or None).

    All or nothing: every file goes to a temporary, renamed into place only once every image was
    predicted; on an error (an unreadable image, a full disk) the temporaries are removed, and so is
    ``out`` when this call created it, so nothing is left."""
    import contextlib

    import cv2

    from ..fsutil import atomic_path, new_folder
    from ..limits import check_memory, net_memory
    from ..nets.deploy import run_batch
    from .pipeline import images_to_batch, read_image

    W, H = predictor.size  # what the checkpoint declares: bounded before any image is read or folder made
    n = min(batch, len(images))
    check_memory(net_memory((W, H), n), f"running the network at {W}x{H} (the checkpoint's size) on {n} image(s)")
    written = []
    with new_folder(out), contextlib.ExitStack() as staged:
        for s in range(0, len(images), batch):
            chunk = images[s:s + batch]
            cut = list(boxes[s:s + batch]) if boxes is not None else [None] * len(chunk)
            arrays = [read_image(p) for p in chunk]
            arrays = [a if b is None else a[b[1]:b[1] + b[3], b[0]:b[0] + b[2]]
                      for a, b in zip(arrays, cut, strict=True)]
            x = images_to_batch(arrays, predictor.size)
            metres = run_batch(predictor, x, cameras, s)[:, 0].cpu().numpy().astype(np.float32)
            for p, m, b in zip(chunk, metres, cut, strict=True):
                npy, png = output_paths(p, out)
                ok, buf = cv2.imencode(".png", colorize(m))
                if not ok:
                    raise UserError("OpenCV could not encode the colour map", png)
                np.save(staged.enter_context(atomic_path(npy, suffix=".npy")), m)
                staged.enter_context(atomic_path(png, suffix=".png")).write_bytes(buf.tobytes())
                written.append({"image": str(p), "npy": str(npy), "png": str(png), "output": predictor.output,
                                "min": float(m.min()), "median": float(np.median(m)), "max": float(m.max()),
                                "crop": None if b is None else list(b)})
            if advance is not None:
                advance(len(chunk))
    return written

