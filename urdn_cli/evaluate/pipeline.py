"""``evaluate(...)``: a split's ground truth against predictions (a file, or a checkpoint run on the
split's frames) under Monodepth2's protocol; returns the eval report (docs/design.md, File formats)
and per-image results.

Four steps, each a function: ``EvalOptions`` checked by ``check_options`` (nothing read); ``plan``
resolves them against the dataset (its layout's defaults, the checkpoint read once, the ground
truth); ``accumulate`` scores the frames one by one into a ``Tally``; ``build_report`` writes the
report. ``evaluate(...)`` and ``run(options)`` do all four.

WoodScape's car-body crops (``crop``, the ``data.crop`` syntax): a checkpoint predicts on the crops
of its own ``data.crop`` (or of ``crop`` when given); a predictions file holds whole images unless
``crop`` names the crops it was predicted on (``"default"``: OmniDet's boxes, on 1280×966 images;
``"[CarN.]CAM=l,t,r,b ..."``: those boxes). Either way each ground-truth map is cut to its line's box
and the prediction, whatever its size, is resized to the box (not to the whole image) and scored
inside it.
"""

from __future__ import annotations

from collections.abc import Callable, Iterator
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..errors import UserError
from . import sources as S
from .metrics import METRICS, best_constant, constant_abs_rel, mean_errors
from .protocol import Protocol, evaluate_image

REPORT_FORMAT = "urdn-eval/1"
DISTANCE_BINS = 2.0
"""Width (m) of the ground-truth distance bins of the error-against-distance curve."""
MAX_DEPTH = 1e4  # metres: the most --min-depth / --max-depth take (the distance bins run to max_depth)


@dataclass
class EvalResult:
    """``report`` (the eval report JSON, docs/design.md: File formats), ``per_image`` rows (index, line,
    calibration, sequence, n_pixels, ratio, metrics; with ``details`` and no median scaling also
    ``constant_abs_rel`` and ``calibration_constant_abs_rel``: the split's and the frame's calibration's
    best constant depth scored on that frame),
    ``by_distance`` bins (edges (B+1,), abs_rel sum (B,), squared-error sum (B,), count (B,)),
    ``sample`` one image's (shape, index, gt, pred) for an error map."""

    report: dict
    per_image: list[dict]
    by_distance: dict
    sample: dict | None = None
    warnings: list[str] = field(default_factory=list)


def _no_track(items, _desc):
    return iter(items)


@dataclass(frozen=True)
class EvalOptions:
    """What one evaluation scores and how: ``urdn eval``'s options (``evaluate`` says what each means)."""

    data_root: str | Path
    split: str = "eigen"
    predictions: str | Path | None = None
    checkpoint: str | Path | None = None
    gt: str | None = None
    camera: str | None = None
    median_scaling: bool = False
    min_depth: float | None = None
    max_depth: float | None = None
    kind: str | None = None
    split_file: str | Path | None = None
    cache_dir: str | Path | None = None
    use_cache: bool = True
    device: str = "cpu"
    batch: int = 8
    rounding: str | None = None
    workers: int | None = None
    details: bool = False
    crop: str | None = None
    mask: str | None = None
    any_camera: bool = False
    luts: str | Path | None = None


def check_options(o: EvalOptions) -> None:
    """UserError on an option that is wrong whatever the data; nothing is read."""
    from ..numeric import in_range
    from . import kitti_protocol as KP

    if (o.predictions is None) == (o.checkpoint is None):
        raise UserError("give exactly one of --predictions FILE or --checkpoint CKPT")
    if o.camera is not None and o.camera not in S.CAMERA_MODES:
        raise UserError(f"--camera must be raw or rectified, got {o.camera!r}")
    if o.kind is not None and o.kind not in ("depth", "disparity"):
        raise UserError(f"--kind must be depth or disparity, got {o.kind!r}")
    for name, v in (("--min-depth", o.min_depth), ("--max-depth", o.max_depth)):
        if v is not None:  # finite and bounded: the error-by-distance bins run to max_depth
            in_range(v, name, 0, MAX_DEPTH, unit=" m")
    if o.min_depth is not None and o.max_depth is not None and not o.min_depth < o.max_depth:
        raise UserError(f"need --min-depth < --max-depth, got {o.min_depth} and {o.max_depth}")
    if o.mask is not None and o.mask not in KP.MASKS:
        raise UserError(f"--mask must be one of {', '.join(KP.MASKS)}, got {o.mask!r}")


@dataclass
class Plan:
    """An evaluation resolved against its data: the split, its layout, the ground truth, what predicts
    and the protocol. ``windows``: per line, the raw camera's Garg crop (H, W) bool, or None;
    ``boxes``: per line, the car-body crop (x0, y0, width, height) or None, or None for no crops.
    ``maps`` / ``ray_z``: a camera-conditioned checkpoint's per-line camera maps ``[(1, C, h, w)]`` and
    (H, W) ray z of its own raw camera (``nets/deploy.ServedCameras``), or None (its own camera's)."""

    opts: EvalOptions
    root: Path
    split_path: Path
    split_name: str
    lines: list
    texts: list[str]
    layout: str
    fps: list
    gtruth: S.GroundTruth
    protocol: Protocol
    mask: str
    predictor: object | None = None
    preds: S.Predictions | None = None
    scale_aware: bool | None = None
    windows: list | None = None
    boxes: list | None = None
    warnings: list[str] = field(default_factory=list)
    maps: list | None = None
    ray_z: list | None = None


def plan(o: EvalOptions, track: Callable[[list, str], Iterator] | None = None) -> Plan:
    """Resolve checked options (``check_options``) against the dataset: the split and its layout's
    defaults (ground truth, camera, mask, crops), the checkpoint (read once) or the predictions file,
    and the ground-truth maps (``track`` shows their progress). Raises UserError on any bad input
    before the predictions are scored."""
    from .. import data
    from ..data.layouts import get_layout
    from . import kitti_protocol as KP

    track = track or _no_track
    root = Path(o.data_root)
    if not root.is_dir():
        raise UserError("data root not found", root)
    split_path, lines = S.resolve_split(root, o.split, None if o.split_file is None else Path(o.split_file))
    texts = [S.line_text(ln) for ln in lines]
    layout = data.detect_layout(root)
    lay = get_layout(layout)
    if lay.no_depth_eval:
        raise UserError(f"{root} is {lay.no_depth_eval}")
    split_name = o.split if o.split_file is None else Path(o.split_file).parent.name or o.split
    gt = o.gt if o.gt is not None else lay.default_gt(split_name)
    warnings: list[str] = []
    from ..data.splits import overlap_warning

    overlap = overlap_warning(split_path, lines)  # OmniDet's test.txt reuses train.txt names
    if overlap:
        warnings.append(overlap)

    predictor = scale_aware = None
    cfg: dict = {}
    camera = o.camera
    if o.checkpoint is not None:
        from ..nets import load_predictor

        predictor = load_predictor(o.checkpoint, device=o.device)  # the one read of the checkpoint
        cfg = getattr(predictor.checkpoint, "config", None) or {}
        scale_aware = not bool(getattr(predictor, "scale_ambiguous", False))
        if camera is None:
            camera = lay.default_camera(predictor.camera.model == "rectilinear")
    if camera is None:
        camera = lay.default_camera()
    if not lay.rectified and camera == "rectified":
        raise UserError(f"--camera rectified needs a KITTI layout; {root} is a {layout} dataset")

    crop = o.crop
    if crop is not None and not lay.car_body_crops and crop.strip() != "none":
        raise UserError(f"--crop names WoodScape's car-body crops; {root} is a {layout} dataset")
    fps = S.frame_paths(root, lines, raw=camera == "raw", layout=layout)
    if predictor is not None:
        S.check_missing(split_path, [(t, fp.image) for t, fp in zip(texts, fps, strict=True)], "image")
    preds = None
    if o.predictions is not None:
        preds = S.load_predictions(Path(o.predictions), len(lines), o.kind, texts)
    if predictor is not None and predictor.camera_input == "none" and camera == "raw":
        # the frames' own lenses, checked before the ground truth is projected (or cached): nothing is written
        calibs = lay.lidar_calibrations(fps, camera)
        cams = [c.get("raw_camera") for c in calibs]
        cut = None
        if lay.car_body_crops and all(c is not None for c in cams):
            cut = crop_boxes(lines, [(c.height, c.width) for c in cams],
                             crop if crop is not None else _cfg_get(cfg, "crop", "default"))
        said = check_blind_frames(predictor, frame_cameras(cams, cut), calibs, o.any_camera)
        warnings += [said] if said else []

    gtruth = S.build_groundtruth(root, split_path, lines, fps, gt, camera, layout,
                                 None if o.cache_dir is None else Path(o.cache_dir), o.use_cache, track, o.rounding,
                                 o.workers)
    fisheye = gtruth.fisheye
    mask = o.mask or KP.default_mask(layout, gtruth.source, fisheye)
    if mask == "garg" and not lay.rectified:
        raise UserError(f"--mask garg needs a KITTI layout (Garg's crop is of KITTI's rectified camera); "
                        f"{root} is a {layout} dataset")
    windows = None
    if mask == "garg" and camera == "raw":
        windows = gtruth.garg_windows()
    try:
        protocol = Protocol(
            min_depth=1e-3 if o.min_depth is None else float(o.min_depth),
            max_depth=(40.0 if fisheye else 80.0) if o.max_depth is None else float(o.max_depth),
            crop=("garg_rays" if windows is not None else "garg") if mask == "garg" else None,
            gt_mask="positive" if mask == "positive" else "range",
            median_scaling=o.median_scaling,
            kind=preds.kind if preds is not None else "depth",
        )
    except ValueError as e:
        raise UserError(f"--min-depth/--max-depth: {e}") from None
    if predictor is not None:
        if camera == "rectified" and predictor.camera.model != "rectilinear":
            warnings.append(f"the checkpoint was trained on a {predictor.camera.model} camera but is evaluated "
                            "on rectified frames")
        if scale_aware is False and not o.median_scaling:
            warnings.append("the model is scale-ambiguous (trained without odometry): consider --median-scaling")

    boxes = None
    if lay.car_body_crops and (predictor is not None or crop is not None):
        # the model saw the car-body crops it was trained with (a checkpoint: its own data.crop) or the
        # predictions are at the crops named: predict on them / resize to them, score inside them
        spec = crop if crop is not None else _cfg_get(cfg, "crop", "default")
        boxes = crop_boxes(lines, [m.shape for m in gtruth.maps], spec)
        if any(b is not None for b in boxes):
            gtruth.maps = [m if b is None else crop_sparse(m, b) for m, b in zip(gtruth.maps, boxes, strict=True)]
    maps = rzs = None
    if predictor is not None and predictor.camera_input != "none":  # every table baked before anything is scored
        maps, rzs = serve_frames(predictor, frame_cameras(gtruth.cameras, boxes), o.luts)
    return Plan(o, root, split_path, split_name, lines, texts, layout, fps, gtruth, protocol, mask, predictor,
                preds, scale_aware, windows, boxes, warnings, maps, rzs)


def frame_cameras(cameras: list | None, boxes: list | None) -> list:
    """Per line, its raw camera at native size (``GroundTruth.cameras``) cut to its crop box, or None
    where it has none (rectified frames)."""
    cameras = cameras or [None] * (len(boxes) if boxes is not None else 0)
    return [cam if cam is None or boxes is None or boxes[i] is None else cam.cropped(*boxes[i])
            for i, cam in enumerate(cameras)]


def check_blind_frames(predictor, cams: list, calibs: list, any_camera: bool) -> str | None:
    """A camera-blind checkpoint on the split's own lenses ``cams`` (per line, or None): each distinct
    one checked by ``nets/deploy.check_blind`` (another lens family or aspect is UserError naming its
    calibration file, the first of ``calibs[i]["files"]``); with ``any_camera``, one warning line (None
    when every lens is one it trained on)."""
    from ..nets.deploy import check_blind

    seen, said = set(), []
    for cam, c in zip(cams, calibs, strict=True):
        if cam is None or cam.geometry_sha256() in seen:
            continue
        seen.add(cam.geometry_sha256())
        w = check_blind(predictor.checkpoint, cam, (c.get("files") or [None])[0], any_camera)
        said += [w] if w else []
    if not said:
        return None
    return said[0] + (f" (and {len(said) - 1} more camera(s) like it)" if len(said) > 1 else "")


def serve_frames(predictor, cams: list, luts) -> tuple[list | None, list | None]:
    """A camera-conditioned checkpoint on the split's own lenses ``cams`` (per line, or None): per line
    its camera's maps and ray z (``nets/deploy.ServedCameras``), each table baked once into ``luts``
    (default training's folder); lines without a raw camera (rectified frames) run on the
    checkpoint's own camera: (None, None) when none has one."""
    if all(c is None for c in cams):
        return None, None
    from ..nets.deploy import ServedCameras

    served = ServedCameras(predictor, luts)
    own = predictor.camera
    maps = [served.maps(own if c is None else c) for c in cams]
    return maps, [served.ray_z(own if c is None else c) for c in cams]


@dataclass
class Tally:
    """What scoring the frames one by one collects: the per-image rows, each calibration's valid
    ground truth (without median scaling), and with ``details`` the distance bins (``edges`` (B+1,) m,
    ``abs_sum``, ``sq_sum``, ``count`` (B,)), every frame's ground truth and one sample."""

    edges: np.ndarray
    abs_sum: np.ndarray
    sq_sum: np.ndarray
    count: np.ndarray
    per_image: list[dict] = field(default_factory=list)
    gts: list[np.ndarray] = field(default_factory=list)
    gts_by_calib: dict[str, list[np.ndarray]] = field(default_factory=dict)
    sample: dict | None = None
    clamped_low: int = 0
    compared: int = 0


def accumulate(p: Plan, track: Callable[[list, str], Iterator] | None = None) -> Tally:
    """Score every prediction against its ground-truth map under ``p.protocol``; UserError on a
    non-finite prediction, a frame the protocol rejects, or fewer predictions than split lines."""
    track = track or _no_track
    o, gtruth, protocol, texts = p.opts, p.gtruth, p.protocol, p.texts
    pred_iter = (_predictions_from_file(p.preds) if p.preds is not None
                 else _predictions_from_checkpoint(p.predictor, p.fps, gtruth.value, o.batch, p.boxes,
                                                   gtruth.cameras, p.maps, p.ray_z))
    edges = np.arange(0.0, protocol.max_depth + DISTANCE_BINS, DISTANCE_BINS)
    nb = len(edges) - 1
    t = Tally(edges, np.zeros(nb), np.zeros(nb), np.zeros(nb, np.int64))
    calib_keys = [calibration_key(ln, fp, p.layout) for ln, fp in zip(p.lines, p.fps, strict=True)]
    seq_keys = sequence_keys(p.lines, p.layout)
    for i, pred in zip(track(list(range(len(p.lines))), "evaluating"), pred_iter, strict=False):
        if not np.isfinite(pred).all():
            where = p.preds.path if p.preds is not None else o.checkpoint
            raise UserError(f"prediction {i} (split line {texts[i]!r}) holds non-finite values", where)
        try:
            res = evaluate_image(gtruth.maps[i], pred, protocol, None if p.windows is None else p.windows[i])
        except ValueError as e:
            raise UserError(f"split line {i + 1} {texts[i]!r}: {e}", p.split_path) from None
        t.per_image.append({"index": i, "line": texts[i], "calibration": calib_keys[i], "sequence": seq_keys[i],
                            "n_pixels": res.n_pixels, "ratio": res.ratio, **res.errors})
        t.clamped_low, t.compared = t.clamped_low + res.clamped_low, t.compared + res.n_pixels
        if not o.median_scaling:
            t.gts_by_calib.setdefault(calib_keys[i], []).append(res.gt)
        if not o.details:
            continue
        t.gts.append(res.gt)
        b = np.clip((res.gt // DISTANCE_BINS).astype(np.int64), 0, nb - 1)
        t.abs_sum += np.bincount(b, np.abs(res.gt - res.pred) / res.gt, nb)
        t.sq_sum += np.bincount(b, (res.gt - res.pred) ** 2, nb)
        t.count += np.bincount(b, minlength=nb)
        if t.sample is None:
            t.sample = {"shape": gtruth.maps[i].shape, "index": res.index, "gt": res.gt, "pred": res.pred,
                        "line": texts[i]}
    if len(t.per_image) != len(p.lines):
        raise UserError(f"got {len(t.per_image)} predictions for {len(p.lines)} split lines")
    return t


def build_report(p: Plan, t: Tally) -> EvalResult:
    """The eval report (docs/design.md, File formats) of a plan's tally, with the per-image rows and
    distance bins."""
    o, protocol, gtruth, predictor = p.opts, p.protocol, p.gtruth, p.predictor
    warnings, per_image = list(p.warnings), t.per_image
    if t.clamped_low:
        warnings.append(f"{t.clamped_low} of {t.compared} predicted depths "
                        f"({100 * t.clamped_low / max(t.compared, 1):.2f} %) were below --min-depth "
                        f"{protocol.min_depth:g} m (zero or negative?) and clamped to it")
    metrics = mean_errors(per_image)
    ratios = np.array([r["ratio"] for r in per_image])
    rep = {
        "format": REPORT_FORMAT,
        "split": p.split_name,
        "split_file": str(p.split_path),
        "data": str(p.root),
        "layout": p.layout,
        "n_images": len(per_image),
        "min_depth": protocol.min_depth,
        "max_depth": protocol.max_depth,
        "crop": protocol.crop,  # garg: Garg's fractions of the image; garg_rays: the raw pixels whose rays fall in
        # the rectified camera's Garg crop; None
        "mask": p.mask,  # kitti_protocol.MASKS
        "median_scaling": protocol.median_scaling,
        # as Monodepth2 prints it: med = median of the ratios, std = std(ratios / med)
        "median_ratio": ({"median": float(np.median(ratios)), "std": float(np.std(ratios / np.median(ratios)))}
                         if o.median_scaling else None),
        "ground_truth": {"source": gtruth.source, "camera": gtruth.camera, "value": gtruth.value,
                         "fisheye": gtruth.fisheye, "pixel_rounding": gtruth.pixel_rounding,
                         "cache": gtruth.cache_file, "from_cache": gtruth.from_cache},
        "prediction_kind": protocol.kind,
        "evaluated": ({"checkpoint": str(o.checkpoint), "output": predictor.output,
                       "size": list(predictor.size), "camera_model": predictor.camera.model,
                       "camera_input": predictor.camera_input, "any_camera": bool(o.any_camera)}
                      if predictor is not None else {"predictions": str(o.predictions)}),
        "scale_aware": p.scale_aware,
        "car_body_crop": bool(p.boxes) and any(b is not None for b in p.boxes),
        "metrics": {k: metrics[k] for k in METRICS},
        "by_calibration": by_calibration(per_image, t.gts_by_calib),
        "warnings": warnings,
    }
    if o.details and t.gts and not o.median_scaling:
        rep["best_constant"] = best_constant(t.gts)
        for row, v in zip(per_image, constant_abs_rel(rep["best_constant"]["value_m"], t.gts), strict=True):
            row["constant_abs_rel"] = float(v)
        for key, info in rep["by_calibration"].items():
            rows = [r for r in per_image if r["calibration"] == key]
            for row, v in zip(rows, constant_abs_rel(info["best_constant"]["value_m"], t.gts_by_calib[key]),
                              strict=True):
                row["calibration_constant_abs_rel"] = float(v)
    by_distance = {"edges": t.edges, "abs_rel_sum": t.abs_sum, "sq_sum": t.sq_sum, "count": t.count}
    return EvalResult(rep, per_image, by_distance, t.sample, warnings)


def run(o: EvalOptions, track: Callable[[list, str], Iterator] | None = None) -> EvalResult:
    """Evaluate one split: ``check_options``, ``plan``, ``accumulate``, ``build_report``."""
    check_options(o)
    p = plan(o, track)
    return build_report(p, accumulate(p, track))


def evaluate(
    data_root: str | Path,
    split: str = "eigen",
    predictions: str | Path | None = None,
    checkpoint: str | Path | None = None,
    gt: str | None = None,
    camera: str | None = None,
    median_scaling: bool = False,
    min_depth: float | None = None,
    max_depth: float | None = None,
    kind: str | None = None,
    split_file: str | Path | None = None,
    cache_dir: str | Path | None = None,
    use_cache: bool = True,
    device: str = "cpu",
    batch: int = 8,
    track: Callable[[list, str], Iterator] | None = None,
    rounding: str | None = None,
    workers: int | None = None,
    details: bool = False,
    crop: str | None = None,
    mask: str | None = None,
    any_camera: bool = False,
    luts: str | Path | None = None,
) -> EvalResult:
    """Evaluate one split (see the module docstring): ``run`` of these ``EvalOptions``. Raises UserError
    on any bad input, before any long work where the problem can be seen up front (missing files, wrong
    prediction count). ``details``: also fill ``by_distance`` and ``sample`` (for ``--plot``), the
    report's ``best_constant`` and each per-image row's constants (``EvalResult``). ``crop``: the
    WoodScape car-body crops the predictions are at (module docstring; default: a checkpoint's
    ``data.crop``, whole images for a predictions file). ``gt``: velodyne | improved | dense (default:
    the layout's ``default_gt``: improved for a KITTI split named ``eigen_benchmark``, as Monodepth2,
    else velodyne). ``mask``: ``kitti_protocol.MASKS`` (default ``kitti_protocol.default_mask``: Garg's
    crop for KITTI LiDAR, every gt > 0 for the improved ground truth; a raw camera's Garg crop is the
    pixels whose rays fall in the rectified camera's). ``track(items, desc)`` wraps the long loops
    (a progress bar). A checkpoint runs on each frame's own raw camera (``serve_frames``): a
    camera-conditioned one on its camera maps (tables in ``luts``), a camera-blind one only on the lens
    families and aspects it trained on unless ``any_camera``."""
    return run(EvalOptions(data_root, split, predictions, checkpoint, gt, camera, median_scaling, min_depth,
                           max_depth, kind, split_file, cache_dir, use_cache, device, batch, rounding, workers,
                           details, crop, mask, any_camera, luts), track)


def sequence_keys(lines, layout: str) -> list[str]:
    """Each split line's sequence, the block of the per-frame statistics (``Layout.sequence_keys``:
    KITTI, its drive folder; WoodScape, the run of consecutive ids it belongs to)."""
    from ..data.layouts import get_layout

    return get_layout(layout).sequence_keys(lines)


def crop_boxes(lines, shapes: list[tuple[int, int]], spec: str) -> list:
    """The car-body crop (x0, y0, width, height) of every WoodScape line (None where there is none)
    for its image of ``shapes`` (H, W), from the training config's ``data.crop``."""
    from ..data import crops as C

    crops = C.parse_crops(spec)
    out = []
    for ln, (h, w) in zip(lines, shapes, strict=True):
        try:
            out.append(C.box_for(crops, ln.frame, ln.side, (w, h)))
        except ValueError as e:
            raise UserError(f"split line {ln}: {e}") from None
    return out


def crop_sparse(m, box):
    """A ground-truth map (``SparseDepth``) cut to the window ``box`` = (x0, y0, width, height)."""
    from .groundtruth import SparseDepth

    x0, y0, w, h = box
    rows, cols = m.rows, m.cols
    sel = (cols >= x0) & (cols < x0 + w) & (rows >= y0) & (rows < y0 + h)
    index = (rows[sel] - y0) * w + (cols[sel] - x0)
    return SparseDepth((int(h), int(w)), index.astype(np.int64), m.value[sel])


def calibration_key(line, fp, layout: str) -> str:
    """The calibration a split line is scored under: ``<date>/image_<cam>`` (KITTI: each date and camera
    its own calibration) or ``<car>/<camera>`` (WoodScape)."""
    from ..data.layouts import get_layout

    return get_layout(layout).calibration_key(line, fp)


def by_calibration(per_image: list[dict], gts: dict[str, list[np.ndarray]]) -> dict:
    """Per calibration (first-seen order): its image count, the seven metrics averaged over its images,
    and (without median scaling) its own best constant depth."""
    out: dict[str, dict] = {}
    for key in dict.fromkeys(r["calibration"] for r in per_image):
        rows = [r for r in per_image if r["calibration"] == key]
        m = mean_errors(rows)
        out[key] = {"n_images": len(rows), "metrics": {k: m[k] for k in METRICS}}
        if gts.get(key):
            out[key]["best_constant"] = best_constant(gts[key])
    return out


def _cfg_get(cfg, key: str, default):
    """A key of a (possibly nested) config mapping: top level first, then any sub-table."""
    if not isinstance(cfg, dict):
        return default
    if key in cfg:
        return cfg[key]
    for v in cfg.values():
        if isinstance(v, dict) and key in v:
            return v[key]
    return default


def _predictions_from_file(preds: S.Predictions) -> Iterator[np.ndarray]:
    for i in range(preds.arrays.shape[0]):
        yield np.asarray(preds.arrays[i], dtype=np.float32)


def read_image(path: Path) -> np.ndarray:
    """An image file -> (H, W, 3) uint8 RGB; UserError when unreadable, truncated, or declaring more than
    ``images.MAX_PIXELS`` (checked on the header, before decoding)."""
    import cv2

    from ..images import read_image as read_checked

    img = read_checked(path, cv2.IMREAD_COLOR)
    return cv2.cvtColor(img, cv2.COLOR_BGR2RGB)


def images_to_batch(images: list[np.ndarray], size: tuple[int, int]):
    """RGB uint8 images (any size) -> (B, 3, H, W) float32 tensor in [0, 1] at ``size`` (W, H)."""
    import cv2
    import torch

    w, h = size
    arr = np.stack([cv2.resize(im, (w, h), interpolation=cv2.INTER_AREA) if im.shape[:2] != (h, w) else im
                    for im in images])
    return torch.from_numpy(arr).permute(0, 3, 1, 2).float().div_(255.0)


def ray_z(camera) -> np.ndarray:
    """(H, W) z component of every pixel's unit ray (0 where the pixel is outside the model)."""
    rays, valid = camera.unproject(camera.pixel_grid())
    return np.where(valid, rays[..., 2], 0.0).astype(np.float32)


def convert_output(metres: np.ndarray, output: str, want: str, rz: np.ndarray) -> np.ndarray:
    """(B, H, W) network output (``output``: depth | distance) -> ``want`` using ray z ``rz`` (H, W)."""
    if output == want:
        return metres
    if output == "distance" and want == "depth":
        return metres * rz
    with np.errstate(divide="ignore"):
        return np.where(rz > 0, metres / np.maximum(rz, 1e-6), 0.0).astype(np.float32)


def frame_ray_z(cameras: list, size: tuple[int, int], fallback, boxes=None) -> list[np.ndarray]:
    """Per frame, the (H, W) ray z at the network's ``size`` (W, H) of that frame's own camera: its
    native raw camera, cut to its crop box (x0, y0, width, height) when given, scaled to ``size``.
    Frames without a camera of their own (rectified evaluation) use ``fallback`` (the checkpoint's).
    Computed once per distinct lens (a split holds a few calibrations over thousands of frames)."""
    import json

    memo: dict[str, np.ndarray] = {}
    out = []
    for i, cam in enumerate(cameras):
        box = None if boxes is None else boxes[i]
        if cam is None:
            cam = fallback
        else:
            if box is not None:
                cam = cam.cropped(*box)
            cam = cam.scaled(*size)
        key = json.dumps(cam.to_dict(), sort_keys=True, default=str)
        if key not in memo:
            memo[key] = ray_z(cam)
        out.append(memo[key])
    return out


def _predictions_from_checkpoint(predictor, fps: list, want: str, batch: int, boxes=None,
                                 cameras: list | None = None, maps: list | None = None,
                                 ray_z: list | None = None) -> Iterator[np.ndarray]:
    """``boxes``: per frame, the crop (x0, y0, width, height) the model sees, or None. ``cameras``: per
    frame, its own raw camera at native size (or None): depth and distance are converted with the
    frame's own rays, not the first training camera's. ``maps`` / ``ray_z``: per frame, a
    camera-conditioned network's camera maps and the ray z of the same table (``Plan``), or None."""
    import torch

    from ..nets.deploy import run_batch

    rzs = None
    if predictor.output != want and ray_z is not None:
        rzs = ray_z
    elif predictor.output != want:
        cams = cameras if cameras else [None] * len(fps)
        rzs = frame_ray_z(cams, predictor.size, predictor.camera, boxes)
    batch = max(1, int(batch))
    for s in range(0, len(fps), batch):
        imgs = [read_image(Path(fp.image)) for fp in fps[s:s + batch]]
        if boxes is not None:
            imgs = [im if b is None else im[b[1]:b[1] + b[3], b[0]:b[0] + b[2]]
                    for im, b in zip(imgs, boxes[s:s + batch], strict=True)]
        x = images_to_batch(imgs, predictor.size)
        with torch.no_grad():
            out = run_batch(predictor, x.to(predictor.device), maps, s)[:, 0].cpu().numpy()
        for j, o in enumerate(out):
            yield o if rzs is None else convert_output(o[None], predictor.output, want, rzs[s + j])[0]
