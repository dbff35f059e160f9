"""Per-epoch validation with the Eigen metrics against dense ground truth, no median scaling.

Ground truth: the item's own ``distance``/``depth`` maps when present (analytic scenes), else the
split line's dense ``.npy`` from ``urdn_cli.data.frame_paths`` (synthetic datasets), else (real data:
no dense ground truth) the frame's LiDAR scan projected through that frame's own calibration, as
``urdn eval`` projects it (``evaluate.sources.build_groundtruth``; a car-body crop cuts the map to the
window the network sees). Predictions are
resized to the ground-truth resolution (bilinear) and compared in the network's own quantity
(z-depth or distance along the ray), clipped to the model's depth range. Alongside, the best
constant predictor (``evaluate.metrics.best_constant``, the same floor ``urdn eval`` reports: the
single value c minimising the image-averaged abs rel), as the floor a model must beat to show it learnt.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import torch
import torch.nn.functional as F


def compute_errors(gt: np.ndarray, pred: np.ndarray) -> dict[str, float]:
    """Monodepth2's Eigen metrics on 1-D arrays of valid pixels ``(N,)`` (``evaluate.metrics``'s, as floats)."""
    from ..evaluate.metrics import compute_errors as ce

    return {k: float(v) for k, v in ce(gt, pred).items()}


def ground_truth(item: dict, output: str, dataset_root=None, raw: bool = True) -> np.ndarray | None:
    """Dense GT ``(H, W)`` float32 for a dataset item (0 = no value) or None when the split has none."""
    key = "distance" if output == "distance" else "depth"
    if key in item:
        return np.asarray(item[key], dtype=np.float32).reshape(item[key].shape[-2:])
    dataset_root = item.get("root", dataset_root)  # a lens zoo's item: its own lens's folder
    if dataset_root is None:
        return None
    try:
        from ..data import frame_paths, parse_line
    except ImportError:
        return None
    sl = parse_line(str(item["line"]))
    fp = frame_paths(dataset_root, sl, raw=raw)
    path = fp.dense_distance if output == "distance" else fp.dense_depth
    if path is None or not path.exists():
        return None
    from ..inputs import load_array

    return load_array(path, "dense ground truth").astype(np.float32)


def _samples(dataset) -> list | None:
    """The ``Sample`` list of a MonoDataset (also inside a ``CachedDataset``), or None."""
    for d in (dataset, getattr(dataset, "base", None)):
        if d is not None and hasattr(d, "samples"):
            return d.samples
    return None


def lidar_ground_truth(dataset, n: int, output: str, dataset_root, raw: bool) -> list[np.ndarray] | None:
    """LiDAR ground truth ``(H, W)`` float32 (0 = no point) of the first ``n`` samples, each projected
    through its own calibration in ``output``'s quantity; None when the dataset has no scans (or its
    quantity is not the network's)."""
    samples = _samples(dataset)
    if dataset_root is None or not samples:
        return None
    from .. import data
    from ..errors import UserError
    from ..evaluate import sources as S

    root = Path(dataset_root)
    lines = [s.line for s in samples[:n]]
    from ..data.layouts import get_layout

    layout = data.detect_layout(root)
    raw = raw or not get_layout(layout).rectified
    fps = S.frame_paths(root, lines, raw=raw, layout=layout)
    if any(fp.velodyne is None for fp in fps):
        return None
    try:
        gt = S.build_groundtruth(root, root / "splits", lines, fps, "velodyne", "raw" if raw else "rectified",
                                 layout, None, False, workers=1)
    except UserError:
        return None
    if gt.value != output:
        return None
    out = []
    for s, m in zip(samples[:n], gt.maps, strict=True):
        d = m.dense()
        if s.crop is not None:
            x0, y0, w, h = s.crop
            d = d[y0:y0 + h, x0:x0 + w]
        out.append(np.ascontiguousarray(d, dtype=np.float32))
    return out


@torch.no_grad()
def validate(
    depth_net,
    dataset,
    output: str,
    depth_range,
    device,
    max_images: int = 200,
    dataset_root=None,
    raw: bool = True,
    gt_cache: dict | None = None,
    camera=None,
) -> dict | None:
    """Eigen metrics (mean over images) of ``depth_net`` on ``dataset`` -> report dict, or None without GT.
    ``camera``: ``item -> camera maps`` for a camera-conditioned network (``train/camera_input.py``)."""
    net = getattr(depth_net, "module", depth_net)
    was_training = net.training
    net.eval()
    lo, hi = depth_range
    per, gts, preds = [], [], []
    n = min(len(dataset), max_images)
    cache = gt_cache if gt_cache is not None else {}
    samples = _samples(dataset)
    try:
        for i in range(n):
            item = dataset[i]
            if i not in cache:
                gt = ground_truth(item, output, dataset_root, raw)
                if gt is None and i == 0 and "root" not in item:  # no dense ground truth: every frame's LiDAR
                    lidar = lidar_ground_truth(dataset, n, output, dataset_root, raw)
                    if lidar is not None:
                        cache.update(enumerate(lidar))
                        cache["source"] = "lidar"
                        gt = lidar[0]
                elif gt is not None and samples and samples[i].crop is not None:  # the window the net sees
                    x0, y0, w, h = samples[i].crop
                    gt = np.ascontiguousarray(gt[y0:y0 + h, x0:x0 + w])
                cache[i] = gt
            gt = cache[i]
            if gt is None:
                return None
            img = item["color"][1].unsqueeze(0).to(device)
            pred = (net(img) if camera is None else net(img, camera(item)))[("metres", 0)].float()
            if tuple(pred.shape[-2:]) != gt.shape:
                pred = F.interpolate(pred, size=gt.shape, mode="bilinear", align_corners=False)
            p = pred[0, 0].cpu().numpy()
            m = (gt > lo) & (gt < hi)
            if not m.any():
                continue
            g, q = gt[m].astype(np.float64), np.clip(p[m], lo, hi).astype(np.float64)
            per.append(compute_errors(g, q))
            gts.append(g)
            preds.append(q)
    finally:
        net.train(was_training)
    if not per:
        return None
    metrics = {k: float(np.mean([e[k] for e in per])) for k in per[0]}
    from ..evaluate.metrics import best_constant
    return {
        "n_images": len(per),
        "ground_truth": cache.get("source", "dense"),
        "quantity": output,
        "median_scaling": False,
        "metrics": metrics,
        "best_constant": best_constant(gts),
    }
