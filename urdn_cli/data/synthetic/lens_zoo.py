"""The lens zoo (``urdn synth OUT --lens-zoo N``): one world rendered through N lenses drawn at random.

Each lens is drawn, seeded by (``seed``, lens index), from the ranges below, and the same synthetic
world (same seed: the same streets, trajectory and capture times) is rendered through it into its own
WoodScape-layout dataset (``OUT/<lens>/``: images, per-image calibration, dense depth and distance,
LiDAR in the vehicle frame, vehicle data, splits), from the same mount (WoodScape's front camera).
Every lens's calibration is also written as ``OUT/calibrations/<lens>.yaml`` (urdn's native format),
and ``OUT/lenses.json`` lists the lenses (family, field of view, parameters, files).

How a lens is drawn (``draw_lens``), every lens at the zoo's one size W×H:

1. the family: lens i takes family ``order[i % 6]`` of a seeded permutation of ``FAMILIES``, so
   any six consecutive lenses cover every family;
2. its distortion parameters, uniformly in the family's ``RANGES`` (polynomial: the WoodScape front
   camera's radial polynomial, normalised to a unit first coefficient, k2..k4 each × U(0.8, 1.2));
3. a horizontal field of view, uniformly in the family's ``hfov`` range (60°–200° over the zoo), and
   the focal length that puts the ray at half of it on the image's left and right edges;
4. that focal length × U(1 − ``FOCAL_SPREAD``, 1 + ``FOCAL_SPREAD``) (±20 %: lens-to-lens variation
   on the nominal design), fy = fx × U(0.99, 1.01), the principal point offset from the image centre
   by U(−3 %, 3 %) of the width and of the height;
5. every parameter kept to 7 significant digits (the precision the synth writer renders a
   Brown-Conrady lens at: KITTI's calibration text);
6. redrawn (from the same stream) until the lens's measured horizontal field of view is within
   60°–200° and at least 90 % of its pixels unproject (a distortion that folds inside the image is
   not a lens).
"""

from __future__ import annotations

import math
import os
import shutil
from collections.abc import Callable
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np

from ...cameras import Camera
from ...errors import UserError

FAMILIES = ("brown_conrady", "polynomial", "double_sphere", "kannala_brandt", "eucm", "rectilinear")
#: per family: horizontal field of view (degrees) and each distortion parameter's uniform range
RANGES: dict[str, dict[str, tuple[float, float]]] = {
    "rectilinear": {"hfov": (60.0, 110.0)},
    "brown_conrady": {"hfov": (60.0, 100.0), "k1": (-0.30, -0.05), "k2": (0.0, 0.10), "k3": (-0.02, 0.0),
                      "p1": (-1e-3, 1e-3), "p2": (-1e-3, 1e-3)},
    "kannala_brandt": {"hfov": (120.0, 200.0), "k1": (-0.01, 0.03), "k2": (-0.01, 0.005),
                       "k3": (-0.002, 0.002), "k4": (-5e-4, 5e-4)},
    "polynomial": {"hfov": (150.0, 200.0), "shape": (0.8, 1.2)},
    "double_sphere": {"hfov": (120.0, 200.0), "xi": (-0.3, 0.0), "alpha": (0.5, 0.65)},
    "eucm": {"hfov": (120.0, 200.0), "alpha": (0.5, 0.7), "beta": (0.9, 1.2)},
}
HFOV_LIMITS = (60.0, 200.0)
FOCAL_SPREAD = 0.2
PRINCIPAL_SPREAD = 0.03
ASPECT_SPREAD = 0.01
MIN_VALID = 0.9
MAX_LENSES = 64
#: WoodScape FV's radial polynomial (00000_FV.json), r(θ) = k1·θ + k2·θ² + k3·θ³ + k4·θ⁴ px at 1280×966
WOODSCAPE_K = (339.749, -31.988, 48.275, -7.201)
#: the zoo's size when ``--size`` is not WxH
ZOO_SIZE = (320, 240)


@dataclass(frozen=True)
class Lens:
    """A drawn lens: ``name`` (``lens_NN_<family>``), its ``camera`` at the zoo's size, its measured
    horizontal field of view in degrees and the draw it took (1 = first)."""

    name: str
    family: str
    camera: Camera
    hfov_deg: float
    attempt: int


def _camera(family: str, size: tuple[int, int], focal: float, shape: dict, cx: float, cy: float,
            aspect: float, name: str) -> Camera:
    W, H = size
    if family == "polynomial":
        k = {f"k{i + 1}": WOODSCAPE_K[i] / WOODSCAPE_K[0] * focal * (shape.get(f"k{i + 1}", 1.0)) for i in range(4)}
        return Camera("polynomial", {**k, "cx": cx, "cy": cy, "aspect_ratio": aspect}, W, H, name=name)
    return Camera(family, {"fx": focal, "fy": focal * aspect, "cx": cx, "cy": cy, **shape}, W, H, name=name)


def _edge_offset(cam: Camera, half_angle: float) -> float:
    """|u − cx| (px) where the ray at ``half_angle`` (rad) off the axis, in the x-z plane, lands; nan
    outside the model's domain."""
    ray = np.array([[math.sin(half_angle), 0.0, math.cos(half_angle)]])
    uv, ok = cam.project(ray)
    return float(uv[0, 0] - cam.params["cx"]) if bool(np.asarray(ok)[0]) else math.nan


def measured_hfov(cam: Camera) -> float:
    """Degrees between the rays of the left and right image edges (u = −0.5, W − 0.5) on the principal
    point's row; nan when either is outside the model's domain."""
    cy = cam.params["cy"]
    rays, ok = cam.unproject(np.array([[-0.5, cy], [cam.width - 0.5, cy]]))
    rays, ok = np.asarray(rays, np.float64), np.asarray(ok)
    if not ok.all():
        return math.nan
    theta = np.arccos(np.clip(rays[:, 2] / np.linalg.norm(rays, axis=1), -1, 1))
    return float(np.degrees(theta.sum()))


def family_order(seed: int) -> list[str]:
    """The seeded permutation of ``FAMILIES`` that lens i takes its family from (``i % 6``)."""
    rng = np.random.default_rng(np.random.SeedSequence([seed, 29]))
    return [FAMILIES[j] for j in rng.permutation(len(FAMILIES))]


def draw_lens(i: int, size: tuple[int, int], seed: int, max_attempts: int = 200) -> Lens:
    """Lens ``i`` of the zoo of ``seed`` at ``size`` (W, H) (module docstring)."""
    family = family_order(seed)[i % len(FAMILIES)]
    ranges = RANGES[family]
    rng = np.random.default_rng(np.random.SeedSequence([seed, 29, i]))
    W, H = size
    name = f"lens_{i:02d}_{family}"
    for attempt in range(1, max_attempts + 1):
        if family == "polynomial":
            shape = {f"k{j}": float(rng.uniform(*ranges["shape"])) for j in (2, 3, 4)}
        else:
            shape = {k: float(rng.uniform(*r)) for k, r in ranges.items() if k != "hfov"}
        hfov = float(rng.uniform(*ranges["hfov"]))
        jitter, aspect = float(rng.uniform(1 - FOCAL_SPREAD, 1 + FOCAL_SPREAD)), float(
            rng.uniform(1 - ASPECT_SPREAD, 1 + ASPECT_SPREAD))
        cx = (W - 1) / 2 + float(rng.uniform(-PRINCIPAL_SPREAD, PRINCIPAL_SPREAD)) * W
        cy = (H - 1) / 2 + float(rng.uniform(-PRINCIPAL_SPREAD, PRINCIPAL_SPREAD)) * H
        unit = _edge_offset(_camera(family, size, 1.0, shape, 0.0, 0.0, 1.0, name), math.radians(hfov / 2))
        if not unit > 0:
            continue
        cam = _camera(family, size, W / 2 / unit * jitter, shape, cx, cy, aspect, name)
        # 7 significant digits: what the synth writer renders a brown_conrady lens at (KITTI's text), so
        # the calibration written is the lens rendered, for every family alike
        cam = cam.with_params(**{k: float(f"{v:e}") for k, v in cam.params.items()})
        got = measured_hfov(cam)
        if not HFOV_LIMITS[0] <= got <= HFOV_LIMITS[1]:
            continue
        _, ok = cam.unproject(cam.pixel_grid())
        if float(np.asarray(ok).mean()) < MIN_VALID:
            continue
        return Lens(name, family, cam, got, attempt)
    raise UserError(f"lens {i} ({family}): no draw within the documented ranges after {max_attempts} tries")


def draw_lenses(n: int, size: tuple[int, int], seed: int) -> list[Lens]:
    """The zoo's ``n`` lenses (``draw_lens`` 0..n−1)."""
    if not 1 <= n <= MAX_LENSES:
        raise UserError(f"--lens-zoo must be 1..{MAX_LENSES} lenses, got {n}")
    return [draw_lens(i, size, seed) for i in range(n)]


def synthesize_zoo(opts, n: int, progress: Callable[[int, int], None] | None = None) -> dict:
    """Write the zoo of ``n`` lenses under ``opts.out`` (a ``writer.SynthOptions``: seed, sequences,
    frames, LiDAR step, threads; its size, else ``ZOO_SIZE``; its camera and layout are the zoo's
    own), holding OUT's lock (one writer per folder). Built beside OUT and renamed at the end: a
    failure leaves nothing. Returns a summary."""
    from ...locking import exclusive

    with exclusive(Path(opts.out), "dataset folder"):
        return _synthesize_zoo(opts, n, progress)


def _synthesize_zoo(opts, n: int, progress: Callable[[int, int], None] | None = None) -> dict:
    from ...strictjson import dumps
    from .writer import synthesize

    out = Path(opts.out)
    if out.exists() and (not out.is_dir() or any(out.iterdir())):
        raise UserError("output exists and is not empty (choose another folder)", out)
    size = tuple(opts.size) if opts.size is not None else ZOO_SIZE
    lenses = draw_lenses(n, size, opts.seed)
    tmp = out.parent / f".{out.name}.zoo-partial-{os.getpid()}"
    shutil.rmtree(tmp, ignore_errors=True)
    (tmp / "calibrations").mkdir(parents=True)
    rows, rendered = [], 0
    try:
        for k, lens in enumerate(lenses):
            calib = tmp / "calibrations" / f"{lens.name}.yaml"
            calib.write_text(lens.camera.to_yaml())

            def step(done: int, total: int, k: int = k) -> None:
                if progress is not None:
                    progress(k * total + done, len(lenses) * total)

            s = synthesize(replace(opts, out=tmp / lens.name, camera=str(calib), layout="woodscape", size=None),
                           step)
            rendered += s["rendered"]
            rows.append({"name": lens.name, "family": lens.family, "hfov_deg": lens.hfov_deg,
                         "model": lens.camera.model, "size": [lens.camera.width, lens.camera.height],
                         "params": dict(lens.camera.params), "calibration": f"calibrations/{lens.name}.yaml",
                         "dataset": lens.name, "attempt": lens.attempt})
        (tmp / "lenses.json").write_text(dumps({"format": "urdn-lens-zoo", "version": 1, "seed": opts.seed,
                                                "size": list(size), "lenses": rows}) + "\n")
        if out.exists():
            out.rmdir()
        os.replace(tmp, out)
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise
    return {"out": str(out), "layout": "lens_zoo", "lenses": rows, "rendered": rendered, "size": list(size),
            "sequences": opts.sequences, "frames": opts.frames, "threads": opts.threads}
