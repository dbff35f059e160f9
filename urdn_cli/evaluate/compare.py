"""Raw against rectified, like for like: one ground truth quantity, one rounding, two views.

Monodepth2's defaults score a rectified model on the LiDAR's forward x with KITTI's ``round(x) − 1``
pixels, and a raw model (``raw_gt``) on camera z: on ``urdn synth`` data (rendered at pixel
centres) that alone moves a perfect predictor's abs rel by a few hundredths between the two. The
comparison protocol removes both differences:

* the value is the camera-frame z of the point in each camera's own frame (raw camera 02 for
  the raw model, rectified camera 02 for the rectified one), what the depth networks predict;
* pixels are ``round(u)`` (``centre``: the centre of the top-left pixel at (0, 0), as rendered);
* two views: ``own`` — every LiDAR point each camera sees, in its own full image with its own
  Garg crop; ``shared`` — only the points that both cameras see (the nearest of its pixel in both
  images, inside both Garg crops and both depth ranges), so the two models are scored on the same
  physical points.

The perfect predictor (each frame's rendered dense z-depth at native size, ``floor``) gives each
view's floor: its abs rel is what the protocol itself costs (sub-pixel offsets at depth edges, the
raw frame's exposure-time offset from the LiDAR sweep).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..errors import UserError
from ..inputs import load_array
from . import groundtruth as G
from .metrics import METRICS, best_constant, constant_abs_rel, mean_errors
from .protocol import Protocol, evaluate_image

VIEWS = ("own", "shared")
ROUNDING = "centre"
CAMERAS = ("raw", "rectified")


@dataclass
class ComparisonSet:
    """The test frames of a KITTI-layout split under the comparison protocol.

    ``maps[view][camera]``: per frame (split order) the ground truth (``SparseDepth``; raw maps at
    the raw camera's native size, rectified maps at the rectified size); ``frames[camera]``: the
    ``FramePaths`` of every frame (raw: the ``_extract`` exposure; rectified: the ``_sync`` frame)."""

    lines: list
    maps: dict[str, dict[str, list[G.SparseDepth]]]
    frames: dict[str, list]

    @property
    def sequences(self) -> list[str]:
        """Each test frame's sequence (its drive folder), split order: the block of the per-frame statistics
        (``experiments/stats.py``)."""
        return [ln.folder for ln in self.lines]


def protocol(view: str) -> Protocol:
    """The scoring protocol of a view: Garg crop for ``own``; none for ``shared`` (its maps are cut
    to both crops already); z-depth in (1e-3, 80) m; no median scaling."""
    if view not in VIEWS:
        raise ValueError(f"view must be one of {', '.join(VIEWS)}, got {view!r}")
    return Protocol(crop="garg" if view == "own" else None)


def build(root: str | Path, split: str = "eigen", rounding: str = ROUNDING, rect_value: str = "depth") -> ComparisonSet:
    """Ground truth of every view and camera for ``root``'s ``split`` test lines (a KITTI layout).

    ``rounding`` and ``rect_value`` (what the rectified ``own`` maps hold, ``groundtruth.RECT_VALUES``)
    default to the comparison protocol; ``"kitti"`` and ``"lidar_x"`` give Monodepth2's defaults."""
    from . import sources as S

    root = Path(root)
    split_path, lines = S.resolve_split(root, split, None)
    fps = {"raw": S.frame_paths(root, lines, raw=True, layout="kitti"),
           "rectified": S.frame_paths(root, lines, raw=False, layout="kitti")}
    texts = [S.line_text(ln) for ln in lines]
    S.check_missing(split_path, [(t, fp.velodyne) for t, fp in zip(texts, fps["raw"], strict=True)],
                    "velodyne scan")
    offset = G.ROUNDING[rounding]
    from ..data.layouts import kitti_raw as KR

    raw_calib, rect_calib = KR.KittiCalib(), KR.KittiCalib()  # one per mode: the cache is keyed by folder
    maps: dict[str, dict[str, list]] = {v: {c: [] for c in CAMERAS} for v in VIEWS}
    for fp in fps["raw"]:
        cid = KR.camera_id(fp)
        a = raw_calib.get(Path(fp.calib_dir), cid, "raw")
        b = rect_calib.get(Path(fp.calib_dir), cid, "rectified")
        velo = G.load_velodyne(fp.velodyne)
        maps["own"]["raw"].append(G.raw_gt(velo, a["raw_extrinsic"], a["raw_camera"], "depth", offset))
        maps["own"]["rectified"].append(G.rectified_gt(velo, b["p_velo2im"], b["rect_shape"], offset, rect_value))
        sa, sb = G.shared_gt(velo, a["raw_extrinsic"], a["raw_camera"], b["p_velo2im"], b["rect_shape"],
                             offset, crop="garg")
        maps["shared"]["raw"].append(sa)
        maps["shared"]["rectified"].append(sb)
    return ComparisonSet(lines, maps, fps)


def score(maps: list[G.SparseDepth], preds, view: str) -> dict[str, float]:
    """Mean of the per-image metrics of ``preds`` (per frame an (h, w) z-depth map, resized to each
    map's size) against ``maps``; adds ``n_pixels`` (the compared LiDAR points, summed) and ``per_frame``
    (every metric and ``n_pixels`` of each frame, split order: lists of F values)."""
    pro = protocol(view)
    rows, counts = [], []
    for gt, pred in zip(maps, preds, strict=True):
        res = evaluate_image(gt, pred, pro)
        rows.append(res.errors)
        counts.append(int(res.n_pixels))
    m = mean_errors(rows)
    per_frame = {**{k: [float(r[k]) for r in rows] for k in METRICS}, "n_pixels": counts}
    return {**{k: float(m[k]) for k in METRICS}, "n_pixels": int(sum(counts)), "per_frame": per_frame}


def constant(maps: list[G.SparseDepth], view: str) -> dict:
    """The best constant depth of a view's ground truth (``metrics.best_constant`` on the points the
    protocol scores) with ``per_frame`` its abs_rel on each frame (F values, split order)."""
    pro = protocol(view)
    gts = [evaluate_image(m, np.ones(m.shape, np.float32), pro).gt for m in maps]
    c = best_constant(gts)
    return {**c, "per_frame": constant_abs_rel(c["value_m"], gts).tolist()}


def constants(cs: ComparisonSet) -> dict[str, dict[str, dict]]:
    """``{view: {camera: constant(...)}}``: the floor a learned model must beat, frame by frame."""
    return {v: {c: constant(cs.maps[v][c], v) for c in CAMERAS} for v in VIEWS}


def perfect(frames: list) -> list[np.ndarray]:
    """Each frame's rendered dense z-depth (H, W) at native size: the perfect predictor."""
    out = []
    for fp in frames:
        if fp.dense_depth is None:
            raise UserError("no dense ground truth (dense_depth .npy) for the perfect predictor", fp.image)
        out.append(np.nan_to_num(load_array(fp.dense_depth, "dense ground truth").astype(np.float32), nan=0.0))
    return out


def floors(cs: ComparisonSet) -> dict[str, dict[str, dict[str, float]]]:
    """``{view: {camera: metrics}}`` of the perfect predictor."""
    dense = {c: perfect(cs.frames[c]) for c in CAMERAS}
    return {v: {c: score(cs.maps[v][c], dense[c], v) for c in CAMERAS} for v in VIEWS}


def predict(checkpoint: str | Path, frames: list, batch: int = 8) -> list[np.ndarray]:
    """A depth checkpoint's (h, w) z-depth for every frame's image (the network's size)."""
    import torch

    from ..nets import load_predictor
    from .pipeline import images_to_batch, read_image

    pred = load_predictor(checkpoint)
    if pred.output != "depth":
        raise UserError(f"the comparison protocol scores z-depth; this model predicts {pred.output}", checkpoint)
    out: list[np.ndarray] = []
    for s in range(0, len(frames), batch):
        x = images_to_batch([read_image(Path(fp.image)) for fp in frames[s:s + batch]], pred.size)
        with torch.no_grad():
            out += list(pred(x)[:, 0].cpu().numpy())
    return out


def evaluate_model(cs: ComparisonSet, checkpoint: str | Path, camera: str) -> dict[str, dict[str, float]]:
    """``{view: metrics}`` of a model trained on ``camera`` (raw | rectified) frames (``score``'s: the means
    and ``per_frame``)."""
    preds = predict(checkpoint, cs.frames[camera])
    return {v: score(cs.maps[v][camera], preds, v) for v in VIEWS}
