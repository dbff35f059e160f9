"""``evaluate()`` as four steps: options checked with nothing read, a plan, the tally, the report; a
checkpoint is read once. The data is the toy layout (``tests/data/toy_layout.py``), registered here."""

from __future__ import annotations

import numpy as np
import pytest

from urdn_cli.data import layouts as L
from urdn_cli.errors import UserError
from urdn_cli.evaluate import pipeline as PL


@pytest.fixture
def toy_root(monkeypatch, tmp_path):
    """Three grey 40x30 frames of a pinhole camera, every scan point 10 m along its ray."""
    monkeypatch.setitem(L.LAYOUTS, "toy", "tests.data.toy_layout")
    from tests.data import toy_layout as T
    from urdn_cli.cameras import Camera

    cam = Camera("rectilinear", dict(fx=20.0, fy=20.0, cx=19.5, cy=14.5), 40, 30, name="toy")
    root = tmp_path / "toy"
    w = T.Writer(root)
    w.calibration(cam)
    for n in range(3):
        w.frame(n, np.full((30, 40, 3), 128, np.uint8), T.points_at(cam, 10.0))
    w.split("toy", [0, 1, 2])
    return root, cam


@pytest.mark.parametrize("opts, message", [
    (dict(), "give exactly one of --predictions FILE or --checkpoint CKPT"),
    (dict(predictions="p.npy", camera="fisheye"), "--camera must be raw or rectified"),
    (dict(predictions="p.npy", kind="inverse"), "--kind must be depth or disparity"),
    (dict(predictions="p.npy", min_depth=5.0, max_depth=2.0), "need --min-depth < --max-depth"),
    (dict(predictions="p.npy", mask="circle"), "--mask must be one of garg, positive, range"),
])
def test_options_are_checked_before_anything_is_read(tmp_path, opts, message):
    """``check_options`` refuses on the options alone: the data folder does not even exist."""
    with pytest.raises(UserError, match=message):
        PL.check_options(PL.EvalOptions(tmp_path / "absent", **opts))
    with pytest.raises(UserError, match=message):  # evaluate() checks them first too
        PL.evaluate(tmp_path / "absent", **opts)


def test_the_steps_give_what_evaluate_gives(toy_root, tmp_path):
    """``plan`` resolves the layout's defaults, ``accumulate`` scores each frame, ``build_report`` makes the
    report; together they are ``evaluate()`` to the number (predictions 11, 10, 12 m against 10 m)."""
    root, _ = toy_root
    preds = tmp_path / "pred.npy"
    np.save(preds, np.stack([np.full((30, 40), v, np.float32) for v in (11.0, 10.0, 12.0)]))
    opts = PL.EvalOptions(root, split="toy", predictions=preds, use_cache=False, details=True)
    plan = PL.plan(opts)
    assert plan.layout == "toy" and plan.mask == "range" and plan.protocol.max_depth == 40.0
    assert plan.gtruth.value == "distance" and plan.boxes is None and plan.windows is None
    tally = PL.accumulate(plan)
    assert [r["abs_rel"] for r in tally.per_image] == pytest.approx([0.1, 0.0, 0.2], abs=1e-6)
    assert int(tally.count.sum()) == 3 * 140 and int(tally.count[4:6].sum()) == 3 * 140  # all at 10 m
    assert list(tally.edges[:3]) == [0.0, 2.0, 4.0] and len(tally.edges) == 21  # 2 m bins to 40 m
    stepwise = PL.build_report(plan, tally).report
    whole = PL.evaluate(root, split="toy", predictions=preds, use_cache=False, details=True).report
    assert stepwise == whole
    assert whole["metrics"]["abs_rel"] == pytest.approx(0.1, abs=1e-6)
    assert whole["best_constant"]["value_m"] == pytest.approx(10.0, abs=1e-4)


def test_a_checkpoint_is_read_once(toy_root, tmp_path, monkeypatch):
    """The predictor and the config (a WoodScape crop's default) come from one read of the file."""
    from urdn_cli.nets import predictor as NP

    from .checkpoint_fixture import make_checkpoint

    root, cam = toy_root
    ckpt = make_checkpoint(tmp_path / "model.pt", cam, size=(64, 32))
    reads = []
    real = NP.load_checkpoint

    def counting(path, *a, **k):
        reads.append(str(path))
        return real(path, *a, **k)

    monkeypatch.setattr(NP, "load_checkpoint", counting)
    res = PL.evaluate(root, split="toy", checkpoint=ckpt, use_cache=False)
    assert reads == [str(ckpt)]
    rep = res.report
    assert rep["n_images"] == 3 and rep["evaluated"]["checkpoint"] == str(ckpt)
    assert rep["evaluated"]["size"] == [64, 32] and rep["scale_aware"] is True
    assert all(np.isfinite(r["abs_rel"]) and r["n_pixels"] == 140 for r in res.per_image)
