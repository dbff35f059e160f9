"""Evaluation against LiDAR and dense ground truth with Monodepth2's protocol.

``compute_errors(gt, pred)`` (metrics.py) and ``evaluate(...)`` (pipeline.py, the eval report of
docs/design.md, File formats) are the public API; groundtruth.py projects scans through a Camera,
protocol.py is one image's Monodepth2 evaluation, sources.py finds a split's files and builds its
ground truth, cache.py stores ground-truth maps, report.py formats results, predict.py runs a
checkpoint on image files.

Conventions (each is stated in the report):

* ``--camera rectified`` (KITTI): Monodepth2's generate_depth_map exactly; the value is the LiDAR's
  forward x (``vel_depth``), not the camera z, as in every published Eigen-split number.
* ``--camera raw`` (KITTI): LiDAR → camera 00 → camera xx (R_xx/T_xx) → the raw lens model (or a
  native ``calib_cam_xx.yaml``); the value is the camera z (distance along the ray for wide-angle
  models). The improved ground truth is lifted through the rectified camera and projected the same
  way; Garg's crop is the raw pixels whose rays fall in the rectified crop (kitti_protocol.py).
* WoodScape layout: LiDAR in the vehicle frame, the calibration's extrinsic, distance along the ray,
  40 m cap, no crop.
* Pixel rounding ``kitti`` (round(x) − 1, Monodepth2's; the default for rectified LiDAR maps) or
  ``centre`` (round(x), urdn's convention and ``urdn synth``'s; the default for raw cameras).
* Masks: ``garg`` (KITTI LiDAR), ``positive`` (gt > 0: the improved ground truth, ``eigen_benchmark``'s
  default), ``range`` (fisheye, WoodScape); ``--mask`` overrides.
"""

from __future__ import annotations

from .metrics import METRICS, compute_errors, mean_errors
from .pipeline import EvalResult, evaluate

__all__ = ["METRICS", "EvalResult", "compute_errors", "evaluate", "mean_errors"]
