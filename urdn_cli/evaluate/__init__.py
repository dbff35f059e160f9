"""Evaluation against LiDAR and dense ground truth with Monodepth2's protocol.

``compute_errors(gt, pred)`` (metrics.py) and ``evaluate(...)`` (pipeline.py, the DESIGN.md report)
are the public API; groundtruth.py projects scans through a Camera, protocol.py is one image's
Monodepth2 evaluation, cache.py stores ground-truth maps, report.py formats results.
"""

from __future__ import annotations

from .metrics import METRICS, compute_errors, mean_errors
from .pipeline import EvalResult, evaluate

__all__ = ["METRICS", "EvalResult", "compute_errors", "evaluate", "mean_errors"]
