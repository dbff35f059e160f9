"""experiments/many_calibrations.py's report: each calibration read against its best constant from the
paired statistics of the per-frame abs rel."""

from __future__ import annotations

import pytest

from .scripts import load


@pytest.fixture(scope="module")
def M():
    return load("many_calibrations")


def _m(a: float) -> dict:
    return {"abs_rel": a, "rmse": 5.0, "a1": 0.6}


def test_report_reads_each_calibration_against_its_constant(M):
    # calibration A: 0.2 on every frame against its constant 0.3 (learned, interval [−0.1, −0.1]); B: 0.35
    # against 0.3 (worse); the split's constant 0.32 on every frame
    per_image = [{"calibration": k, "sequence": f"{k}/drive4", "abs_rel": v, "calibration_constant_abs_rel": 0.3,
                  "constant_abs_rel": 0.32} for k, v in (("A", 0.2),) * 4 + (("B", 0.35),) * 4]
    ev = {"n_images": 8, "metrics": _m(0.275), "best_constant": {"abs_rel": 0.32},
          "by_calibration": {"A": {"n_images": 4, "metrics": _m(0.2), "best_constant": {"abs_rel": 0.3}},
                             "B": {"n_images": 4, "metrics": _m(0.35), "best_constant": {"abs_rel": 0.3}}}}
    res = {"steps": 10, "seed": 0, "threads": 1, "train": {"calibrations": 2, "steps": 10, "train_seconds": 60.0},
           "eval": ev, "per_image": per_image, "cameras": {}}
    md = M.report_md(res)
    assert "| A | 4 | 0.200 | 5.00 | 0.600 | 0.300 | -0.100 [-0.100, -0.100] | learned |" in md
    assert "| B | 4 | 0.350 | 5.00 | 0.600 | 0.300 | +0.050 [+0.050, +0.050] | worse than the constant |" in md
    assert "| **all** | 8 | 0.275 | 5.00 | 0.600 | 0.320 |" in md and "not shown to have learned" in md
    assert "- A against the best constant depth, abs rel difference: -0.100 (95 % interval -0.100 to -0.100" in md
    # without per-frame numbers (an older results.json) the table has no reading
    assert "| A | 4 | 0.200 | 5.00 | 0.600 | 0.300 | | |" in M.report_md({**res, "per_image": []})
