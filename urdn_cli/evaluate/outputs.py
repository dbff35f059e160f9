"""Predictions people use (``urdn predict --input-size --side-by-side --video OUT.mp4 --ply``): depth at
the input's size, a picture of the input beside its colour-mapped depth, a side-by-side video, and
point clouds coloured by the image.

**Back to the input's size.** The network runs at its training size on the training camera, which is
the input's lens scaled (``Camera.scaled``: the pixel-centre rule ``u_t = (u + ½)·w/W − ½``). Input
pixel ``u`` and training pixel ``u_t`` see the same ray, so the distance along it, and the z-depth
(distance × the ray's z), are the same too: ``to_input_size`` is a bilinear resize on exactly those
pixel centres (OpenCV's ``INTER_LINEAR`` uses them), with no rescaling of the values.

**Point clouds.** ``points`` builds one 3-D point per pixel in the camera frame (x right, y down, z
forward; metres) from the input-size camera's unit rays: distance × ray, or depth / r_z × ray for a
depth output; pixels outside the lens model, or with no positive value, are left out. ``write_ply``
writes them as binary little-endian PLY (float x, y, z; uchar red, green, blue).

``predict_outputs`` runs a predictor over image files and writes, per image, ``<stem>_depth.npy`` and
``<stem>_depth.png`` (at the input's size with ``input_size``), ``<stem>_side.png``
(``side_by_side``) and ``<stem>.ply`` (``ply``), and one ``video`` of the side-by-side frames (mp4v);
all or nothing, as ``predict.predict_images``.
"""

from __future__ import annotations

import contextlib
from collections.abc import Callable
from pathlib import Path

import numpy as np

from ..errors import UserError


def to_input_size(metres: np.ndarray, size: tuple[int, int]) -> np.ndarray:
    """(h, w) metres at the training size -> (H, W) float32 at ``size`` = (W, H): bilinear on pixel
    centres (module docstring); the values are not rescaled (the same rays see the same distances)."""
    import cv2

    m = np.ascontiguousarray(metres, dtype=np.float32)
    W, H = int(size[0]), int(size[1])
    if m.shape == (H, W):
        return m
    return cv2.resize(m, (W, H), interpolation=cv2.INTER_LINEAR)


def points(metres: np.ndarray, output: str, camera) -> tuple[np.ndarray, np.ndarray]:
    """(xyz (N, 3) float32 metres in the camera frame, flat pixel index (N,)) of the (H, W) ``metres``
    (``output``: "depth" or "distance") through ``camera`` (at (W, H)); pixels the model cannot
    unproject, or without a positive finite value, are left out."""
    H, W = metres.shape
    if (camera.width, camera.height) != (W, H):
        raise ValueError(f"the camera is {camera.width}x{camera.height}, the depth map {W}x{H}")
    rays, valid = camera.unproject(camera.pixel_grid())
    rays = rays.reshape(-1, 3).astype(np.float64)
    m = np.asarray(metres, np.float64).reshape(-1)
    ok = valid.reshape(-1) & np.isfinite(m) & (m > 0) & np.isfinite(rays).all(1)
    if output == "depth":
        ok &= rays[:, 2] > 1e-6
        scale = np.where(ok, m / np.where(ok, rays[:, 2], 1.0), 0.0)
    elif output == "distance":
        scale = m
    else:
        raise ValueError(f"output must be depth or distance, got {output!r}")
    idx = np.flatnonzero(ok)
    return (rays[idx] * scale[idx, None]).astype(np.float32), idx


def ply_bytes(xyz: np.ndarray, rgb: np.ndarray) -> bytes:
    """Binary little-endian PLY of ``xyz`` (N, 3) metres and ``rgb`` (N, 3) uint8."""
    xyz = np.ascontiguousarray(xyz, np.float32).reshape(-1, 3)
    rgb = np.ascontiguousarray(rgb, np.uint8).reshape(-1, 3)
    if len(xyz) != len(rgb):
        raise ValueError(f"{len(xyz)} points but {len(rgb)} colours")
    head = ("ply\nformat binary_little_endian 1.0\ncomment urdn predict: camera frame (x right, y down, z forward), "
            f"metres\nelement vertex {len(xyz)}\nproperty float x\nproperty float y\nproperty float z\n"
            "property uchar red\nproperty uchar green\nproperty uchar blue\nend_header\n").encode()
    rec = np.empty(len(xyz), dtype=[("p", "<f4", 3), ("c", "u1", 3)])
    rec["p"], rec["c"] = xyz, rgb
    return head + rec.tobytes()


def read_ply(path: Path) -> tuple[np.ndarray, np.ndarray]:
    """(xyz (N, 3) float32, rgb (N, 3) uint8) of a file ``ply_bytes`` wrote (for checks and tests)."""
    data = Path(path).read_bytes()
    end = data.index(b"end_header\n") + len(b"end_header\n")
    n = int(next(ln for ln in data[:end].decode().splitlines() if ln.startswith("element vertex")).split()[2])
    rec = np.frombuffer(data[end:], dtype=[("p", "<f4", 3), ("c", "u1", 3)], count=n)
    return rec["p"].copy(), rec["c"].copy()


def side_by_side(bgr: np.ndarray, metres: np.ndarray) -> np.ndarray:
    """(H, W, 3) uint8 BGR input and (h, w) metres -> (H, 2W, 3) uint8 BGR: the input, then the colour
    map (``predict.colorize``) at the input's size."""
    from .predict import colorize

    H, W = bgr.shape[:2]
    return np.concatenate([bgr, colorize(to_input_size(metres, (W, H)))], axis=1)


def output_files(image: Path, out: Path, side: bool, ply: bool) -> list[Path]:
    """Every file ``predict_outputs`` writes for ``image`` beside ``predict.output_paths``'s two."""
    from .predict import output_paths

    extra = ([out / f"{image.stem}_side.png"] if side else []) + ([out / f"{image.stem}.ply"] if ply else [])
    return [*output_paths(image, out), *extra]


class _Video:
    """A side-by-side video written to a temporary (``staged``), renamed into place with the rest."""

    def __init__(self, path: Path, fps: float, staged: contextlib.ExitStack) -> None:
        from ..fsutil import atomic_path

        self.path, self.fps = Path(path), float(fps)
        self.tmp = staged.enter_context(atomic_path(self.path, suffix=self.path.suffix or ".mp4"))
        self.writer, self.size = None, None
        staged.callback(self.close)

    def write(self, frame: np.ndarray) -> None:
        import cv2

        h, w = frame.shape[:2]
        if self.writer is None:
            self.size = (w, h)
            self.writer = cv2.VideoWriter(str(self.tmp), cv2.VideoWriter_fourcc(*"mp4v"), self.fps, (w, h))
            if not self.writer.isOpened():
                raise UserError("OpenCV cannot write this video (mp4v)", self.path)
        if (w, h) != self.size:
            frame = cv2.resize(frame, self.size, interpolation=cv2.INTER_AREA)
        self.writer.write(frame)

    def close(self) -> None:
        if self.writer is not None:
            self.writer.release()
            self.writer = None


def size_warnings(trained, images: list[Path], given=None) -> list[str]:
    """One line per input size whose aspect (W/H) is more than 10 % off the camera it is read as
    (``given``, the images' calibration, else the checkpoint's ``trained`` camera): the image is then
    another camera's, or stretched into this one (a 608x224 frame into a 128x96 fisheye model).
    Sizes come from the files' headers (``images.image_size``)."""
    from collections import Counter

    from ..images import image_size

    cam = given if given is not None else trained
    b = cam.width / cam.height
    out = []
    for (w, h), n in Counter(image_size(p) for p in images).items():
        a = w / h
        if abs(a / b - 1) > 0.10:
            whose = "the calibration" if given is not None else "the model's camera"
            hint = "" if given is not None else "; pass --calib with the images' calibration to compare the lens"
            out.append(f"{n} image(s) are {w}x{h} (aspect {a:.2f}) but {whose} is {cam.width}x{cam.height} "
                       f"(aspect {b:.2f}): they are stretched {a / b:.2f}x into it{hint}")
    return out


def expand_videos(inputs: list[Path]) -> list[Path]:
    """``inputs`` with each video file (``layouts.frames.VIDEO_SUFFIXES``) replaced by its frames, decoded
    once into the cache (``layouts.frames.decoded_frames``), in order; other paths as given."""
    from ..data.layouts.frames import VIDEO_SUFFIXES, decoded_frames

    out: list[Path] = []
    for p in map(Path, inputs):
        if p.is_file() and p.suffix.lower() in VIDEO_SUFFIXES:
            out.extend(decoded_frames(p))
        else:
            out.append(p)
    return out


def predict_outputs(predictor, images: list[Path], out: Path, batch: int = 4, input_size: bool = False,
                    side: bool = False, ply: bool = False, video: Path | None = None, fps: float = 10.0,
                    camera=None, advance: Callable[[int], None] | None = None,
                    boxes: list | None = None, maps: list | None = None) -> list[dict]:
    """Run ``predictor`` on image files and write what the module docstring lists. ``maps``: per image,
    the camera maps a camera-conditioned predictor runs it with (``predict.predict_images``'s
    ``cameras``), or None. ``camera``: the
    images' own calibration (any size: scaled to each image's) for the point clouds; default the
    checkpoint's camera scaled to each image's size. ``boxes``: per image, the crop (x0, y0, width,
    height) cut before resizing, or None (the outputs are then the crop's). Returns one record per
    image: image, npy, png, side, ply, size (W, H of the npy), output, min, median, max, points."""
    import cv2

    from ..fsutil import atomic_path, new_folder
    from ..limits import check_memory, net_memory
    from ..nets.deploy import run_batch
    from .pipeline import images_to_batch, read_image
    from .predict import colorize, output_paths

    W, H = predictor.size
    n = min(batch, len(images))
    check_memory(net_memory((W, H), n), f"running the network at {W}x{H} (the checkpoint's size) on {n} image(s)")
    lens = camera if camera is not None else predictor.camera
    written: list[dict] = []
    cams: dict[tuple[int, int], object] = {}

    def png(path: Path, img: np.ndarray, staged) -> None:
        ok, buf = cv2.imencode(".png", img)
        if not ok:
            raise UserError("OpenCV could not encode the image", path)
        staged.enter_context(atomic_path(path, suffix=".png")).write_bytes(buf.tobytes())

    with new_folder(out), contextlib.ExitStack() as staged:
        vid = _Video(video, fps, staged) if video is not None else None
        for s in range(0, len(images), batch):
            chunk = images[s:s + batch]
            cut = list(boxes[s:s + batch]) if boxes is not None else [None] * len(chunk)
            rgbs = [read_image(p) for p in chunk]
            rgbs = [a if b is None else a[b[1]:b[1] + b[3], b[0]:b[0] + b[2]] for a, b in zip(rgbs, cut, strict=True)]
            metres = run_batch(predictor, images_to_batch(rgbs, predictor.size), maps, s)[:, 0]
            metres = metres.cpu().numpy().astype(np.float32)
            for p, rgb, m in zip(chunk, rgbs, metres, strict=True):
                h, w = rgb.shape[:2]
                full = to_input_size(m, (w, h)) if input_size else m
                npy, cpng = output_paths(p, out)
                np.save(staged.enter_context(atomic_path(npy, suffix=".npy")), full)
                png(cpng, colorize(full), staged)
                rec = {"image": str(p), "npy": str(npy), "png": str(cpng), "side": None, "ply": None,
                       "size": [full.shape[1], full.shape[0]], "output": predictor.output, "min": float(full.min()),
                       "median": float(np.median(full)), "max": float(full.max()), "points": None}
                bgr = np.ascontiguousarray(rgb[..., ::-1])
                if side or vid is not None:
                    pair = side_by_side(bgr, m)
                    if side:
                        rec["side"] = str(out / f"{p.stem}_side.png")
                        png(Path(rec["side"]), pair, staged)
                    if vid is not None:
                        vid.write(pair)
                if ply:
                    if (w, h) not in cams:
                        cams[(w, h)] = lens if (lens.width, lens.height) == (w, h) else lens.scaled(w, h)
                    xyz, idx = points(to_input_size(m, (w, h)), predictor.output, cams[(w, h)])
                    rec["ply"], rec["points"] = str(out / f"{p.stem}.ply"), int(len(xyz))
                    staged.enter_context(atomic_path(Path(rec["ply"]), suffix=".ply")).write_bytes(
                        ply_bytes(xyz, rgb.reshape(-1, 3)[idx]))
                written.append(rec)
            if advance is not None:
                advance(len(chunk))
        if vid is not None:
            vid.close()
    return written
