"""Per-frame metrics for the paired statistics (experiments/stats.py): the comparison protocol's
``score`` and ``constant`` frame by frame, and ``evaluate(details=True)`` / ``urdn eval --per-image``
with each frame's sequence and the best constant's abs rel on it."""

from __future__ import annotations

import csv

import numpy as np
import pytest
from typer.testing import CliRunner

from urdn_cli.cli.main import app
from urdn_cli.data.splits import SplitLine
from urdn_cli.evaluate import compare as C
from urdn_cli.evaluate.groundtruth import SparseDepth
from urdn_cli.evaluate.metrics import METRICS, best_constant, constant_abs_rel
from urdn_cli.evaluate.pipeline import evaluate, sequence_keys

from . import kitti_fixture as K
from . import monodepth2_reference as md2


def _map(values: list[float], shape=(4, 5)) -> SparseDepth:
    return SparseDepth(shape, np.arange(len(values), dtype=np.int64), np.array(values, np.float32))


def test_score_per_frame_by_hand():
    maps = [_map([2.0, 4.0]), _map([1.0, 1.0, 2.0])]
    preds = [np.full((4, 5), 3.0, np.float32), np.full((4, 5), 1.0, np.float32)]
    m = C.score(maps, preds, "shared")  # no crop
    # frame 0: (|2−3|/2 + |4−3|/4) / 2 = 0.375; frame 1: (0 + 0 + 1/2) / 3 = 1/6
    assert m["per_frame"]["abs_rel"] == pytest.approx([0.375, 1 / 6])
    assert m["per_frame"]["n_pixels"] == [2, 3] and m["n_pixels"] == 5
    for k in METRICS:  # the means are the per-frame means, as before
        assert m[k] == pytest.approx(np.mean(m["per_frame"][k]))
    assert m["abs_rel"] == pytest.approx((0.375 + 1 / 6) / 2)


def test_constant_per_frame():
    maps = [_map([2.0, 4.0]), _map([1.0, 1.0, 2.0])]
    c = C.constant(maps, "shared")
    ref = best_constant([np.array([2.0, 4.0]), np.array([1.0, 1.0, 2.0])])
    assert c["value_m"] == ref["value_m"] and c["abs_rel"] == pytest.approx(ref["abs_rel"])
    v = ref["value_m"]
    assert c["per_frame"] == pytest.approx([(abs(v - 2) / 2 + abs(v - 4) / 4) / 2,
                                            (2 * abs(v - 1) + abs(v - 2) / 2) / 3])
    assert np.mean(c["per_frame"]) == pytest.approx(c["abs_rel"])
    assert constant_abs_rel(2.0, [np.array([2.0, 4.0])]).tolist() == [0.25]


def test_woodscape_sequences_are_runs_of_consecutive_ids():
    lines = [SplitLine("", f, cam) for f in (10, 11, 12, 20, 21) for cam in ("FV", "RV")]
    keys = sequence_keys(lines, "woodscape")
    assert keys[:6] == ["ids 10-12"] * 6 and keys[6:] == ["ids 20-21"] * 4
    assert sequence_keys([SplitLine("d/x_sync", 1, "l")], "kitti") == ["d/x_sync"]


@pytest.fixture(scope="module")
def two_drives(tmp_path_factory):
    root = tmp_path_factory.mktemp("per_frame")
    rng = np.random.default_rng(5)
    lines = []
    for drive in ("2011_09_26_drive_0001", "2011_09_26_drive_0002"):
        lines += K.write_layout(root, [K.street_scan(rng, beams=32, azimuths=600) for _ in range(2)], drive=drive)
    (root / "splits" / "eigen" / "test_files.txt").write_text("\n".join(lines) + "\n")
    disp = K.disparities_from_gt(md2.export_gt_depths(lines, str(root)), rng)
    np.save(root / "pred.npy", (1.0 / disp).astype(np.float32))
    return root, lines


def test_evaluate_details_gives_sequences_and_constants(two_drives):
    root, lines = two_drives
    res = evaluate(root, predictions=root / "pred.npy", kind="depth", use_cache=False, details=True)
    rows = res.per_image
    assert [r["sequence"] for r in rows] == [ln.split()[0] for ln in lines]
    assert len({r["sequence"] for r in rows}) == 2
    c = res.report["best_constant"]
    assert np.mean([r["constant_abs_rel"] for r in rows]) == pytest.approx(c["abs_rel"], rel=1e-9)
    # one calibration here: its own constant is the split's
    (key, info), = res.report["by_calibration"].items()
    assert [r["calibration_constant_abs_rel"] for r in rows] == pytest.approx([r["constant_abs_rel"] for r in rows])
    assert np.mean([r["abs_rel"] for r in rows]) == pytest.approx(res.report["metrics"]["abs_rel"])
    # without details: no constants (the report as before), the sequence all the same
    plain = evaluate(root, predictions=root / "pred.npy", kind="depth", use_cache=False)
    assert "best_constant" not in plain.report and "constant_abs_rel" not in plain.per_image[0]
    assert [r["sequence"] for r in plain.per_image] == [r["sequence"] for r in rows]
    assert plain.report["metrics"] == res.report["metrics"]


def test_per_image_csv_has_the_sequence_and_the_constant(two_drives, tmp_path):
    root, lines = two_drives
    r = CliRunner().invoke(app, ["eval", "--data", str(root), "--predictions", str(root / "pred.npy"), "--kind",
                                 "depth", "--no-cache", "--per-image", str(tmp_path / "per.csv")])
    assert r.exit_code == 0, r.stderr
    rows = list(csv.DictReader((tmp_path / "per.csv").open()))
    assert [x["sequence"] for x in rows] == [ln.split()[0] for ln in lines]
    ref = evaluate(root, predictions=root / "pred.npy", kind="depth", use_cache=False, details=True).per_image
    assert [float(x["constant_abs_rel"]) for x in rows] == pytest.approx([x["constant_abs_rel"] for x in ref])
    assert [float(x["abs_rel"]) for x in rows] == pytest.approx([x["abs_rel"] for x in ref])
