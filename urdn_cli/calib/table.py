"""Write ``docs/conversions.md``: real lenses converted to every other model, with honest residuals.

    python -m urdn_cli.calib.table KITTI_CALIB_CAM_TO_CAM WOODSCAPE_JSON [--mei CAMODOCAL_MEI_YAML]
                                   [--out docs/conversions.md] [--grid 100] [--camera 02]

The source cameras are KITTI raw camera 02, WoodScape FV and a Mei camera. The Mei camera is
VINS-Fusion's EuRoC cam0 ``cam0_mei.yaml``, built in unless ``--mei`` gives the file. Each is fitted
to each of the other eight models, as ``urdn calib convert`` fits. The grid has ``--grid`` columns
over the whole image, plus its border. The table gives:

- the rms, p99 and max reprojection error in pixels over the uniform grid;
- the max over the image border;
- the coverage: the fraction of the source's valid pixels that the target can represent at all.
"""

from __future__ import annotations

import argparse
import math
import time
from pathlib import Path

from ..cameras import MODELS, Camera
from . import read_camera
from .fit import FitResult, convert
from .plot import max_incidence


def rows(source: Camera, grid: int, extra_angles: tuple[float, ...] = ()) -> list[tuple[str, FitResult, float]]:
    """Every other model over the whole image, then rectilinear within each of ``extra_angles``."""
    out = []
    for model in MODELS:
        if model == source.model:
            continue
        t = time.perf_counter()
        out.append((f"`{model}`", convert(source, model, nx=grid), time.perf_counter() - t))
    for a in extra_angles:
        t = time.perf_counter()
        out.append((f"`rectilinear`, θ < {a:g}° only", convert(source, "rectilinear", nx=grid, max_angle_deg=a),
                    time.perf_counter() - t))
    return out


def back_section(title: str, results: list[tuple[str, FitResult, float]], grid: int) -> str:
    """Each fitted camera of ``results`` converted back to the source's model.

    Its residuals are given against the intermediate, which is what the fit saw. They are also given
    against the original: the round trip's real cost.
    """
    target = results[0][1].camera.fit["origin"]["model"]
    lines = [f"## {title}", "",
             f"Each camera fitted above converted back to `{target}` (`urdn calib convert FITTED --to {target}`): "
             "residuals against the intermediate camera it was fitted to, and against the original (the "
             "`origin_*` of the report), rms over the uniform grid and max over grid and border.", "",
             "| intermediate | rms px vs intermediate | max px vs intermediate | rms px vs original | "
             "max px vs original |", "| --- | ---: | ---: | ---: | ---: |"]
    for model, r, _ in results:
        back = convert(r.camera, target, nx=grid)
        o = back.origin or {}
        worst = max(back.max_px, back.border_max_px) if math.isfinite(back.border_max_px) else back.max_px
        o_worst = max(o.get("max_px", math.nan), o.get("border_max_px", math.nan))
        lines.append(f"| {model} | {_f(back.rms_px)} | {_f(worst)} | {_f(o.get('rms_px', math.nan))} | "
                     f"{_f(o_worst)} |")
    return "\n".join(lines + [""])


def _f(x: float, digits: int = 3) -> str:
    if not math.isfinite(x):
        return "—"
    return f"{x:.{digits}f}" if x < 100 else f"{x:.0f}"


def section(title: str, source: Camera, results: list[tuple[str, FitResult, float]], grid: int) -> str:
    fov = source.fov_deg()
    lines = [
        f"## {title}",
        "",
        f"Source: `{source.model}`, {source.width}x{source.height}, horizontal / vertical / diagonal field of "
        f"view {fov['horizontal']:.1f}° / {fov['vertical']:.1f}° / {fov['diagonal']:.1f}°, largest incidence "
        f"angle in the image {math.degrees(max_incidence(source)):.1f}°. Grid: {grid} columns "
        f"({results[0][1].n_points} valid pixels with the border).",
        "",
        "| target model | rms px (grid) | p99 px (grid) | max px (grid) | max px (border) | coverage |",
        "| --- | ---: | ---: | ---: | ---: | ---: |",
    ]
    for model, r, _ in results:
        lines.append(f"| {model} | {_f(r.rms_px)} | {_f(r.p99_px)} | {_f(r.max_px)} | {_f(r.border_max_px)} | "
                     f"{100 * r.coverage:.2f} % |")
    notes = []
    for model, r, _ in results:
        if model == "`double_sphere`" and abs(r.camera.params["xi"]) < 1e-4:
            a = r.camera.params["alpha"]
            notes.append(f"The best Double Sphere has ξ ≈ 0 ({r.camera.params['xi']:.1e}): it is then the UCM "
                         f"(ξ_ucm = α/(1−α) = {a / (1 - a):.4f}, f_ucm = f/(1−α)), hence the same residuals.")
        if model in ("`rectilinear`", "`brown_conrady`") and r.coverage < 1:
            notes.append(f"{model} holds only the rays in front of the camera ({100 * r.coverage:.1f} % of the "
                         "pixels); fitted to all of them, its residuals are in the hundreds of pixels: do not use it "
                         "for this lens.")
    if notes:
        lines += [""] + [f"- {n}" for n in notes]
    lines += ["", "<details><summary>fitted parameters</summary>", "", "| target | parameters |", "| --- | --- |"]
    for model, r, _ in results:
        ps = ", ".join(f"{k} = {v:.8g}" for k, v in r.camera.params.items())
        lines.append(f"| {model} | {ps} |")
    lines += ["", "</details>", ""]
    return "\n".join(lines)


HEADER = """# Converting real lenses between models

`urdn calib convert FILE --to MODEL` fits the target model to the source over its whole image by
nonlinear least squares on the pixel reprojection error (every parameter, principal point included;
several model-specific starts; the image size fixed). The numbers below are what that gives for three
real calibrations: the residuals are those of the written model, over the pixels it can represent.
rms, p99 and max are over a uniform grid of pixel centres (it samples the image area evenly); the
**border** column is the largest residual on the image's outermost pixels, sampled at 4× the grid
density, where a fit is usually worst. **coverage** is the fraction of the source's valid pixels the
target can represent at all. A rectilinear or
Brown-Conrady model cannot see past 90°: for the 190° WoodScape lens it is fitted to the rays in front
of the camera and its coverage says what is lost (and its residuals say that it should not be used).

The last rows of the WoodScape table are `--max-angle`: the pinhole that best matches the centre of
the fisheye; their coverage is what the crop gives up.

The third source is a Mei camera (the unified model with radtan distortion: Kalibr `omni-radtan`,
CamOdoCal `MEI`), VINS-Fusion's EuRoC cam0 calibration (`config/euroc/cam0_mei.yaml`, ξ = 3.63).

Regenerate with `python -m urdn_cli.calib.table KITTI/calib_cam_to_cam.txt WOODSCAPE/00000_FV.json`.
"""

#: VINS-Fusion config/euroc/cam0_mei.yaml (CamOdoCal MEI of the EuRoC cam0), 752x480
VINS_EUROC_MEI = dict(fx=2.1387619122017772e+03, fy=2.1315886210259278e+03, cx=3.6119856633263799e+02,
                      cy=2.4827644773395667e+02, xi=3.6313355285286337e+00, k1=1.1757726639872075e+00,
                      k2=1.5491281051140213e+01, p1=-8.1237172954550494e-04, p2=6.7297684030310243e-04)


def build(kitti: Path, woodscape: Path, grid: int = 100, camera: str = "02", mei: Path | None = None) -> str:
    k = read_camera(kitti, camera=camera)
    w = read_camera(woodscape)
    m = read_camera(mei) if mei is not None else Camera("mei", VINS_EUROC_MEI, 752, 480, name="euroc_cam0_mei")
    parts = [HEADER]
    parts.append(section(f"KITTI raw camera {camera} (Brown-Conrady, 2011_09_26)", k, rows(k, grid), grid))
    parts.append(section(f"WoodScape {w.name} (radial polynomial, 190° fisheye)", w, rows(w, grid, (45.0, 60.0)),
                         grid))
    mei_rows = rows(m, grid)
    parts.append(section("EuRoC cam0 as a Mei camera (VINS-Fusion cam0_mei.yaml, unified + radtan)", m,
                         mei_rows, grid))
    parts.append(back_section("Back to Mei from each of the eight", mei_rows, grid))
    return "\n".join(parts)


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(prog="python -m urdn_cli.calib.table", description=__doc__.splitlines()[0])
    ap.add_argument("kitti", type=Path)
    ap.add_argument("woodscape", type=Path)
    ap.add_argument("--out", type=Path, default=Path("docs/conversions.md"))
    ap.add_argument("--grid", type=int, default=100)
    ap.add_argument("--camera", default="02")
    ap.add_argument("--mei", type=Path, default=None)
    a = ap.parse_args(argv)
    from ..fsutil import write_text_atomic

    write_text_atomic(a.out, build(a.kitti, a.woodscape, a.grid, a.camera, a.mei))
    print(f"wrote {a.out}")


if __name__ == "__main__":
    main()
