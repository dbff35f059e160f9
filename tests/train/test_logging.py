"""metrics.jsonl and TensorBoard: every loss term, lr and validation metric; sample images; resume purge."""

from __future__ import annotations

import json

import numpy as np
import pytest
import torch

from urdn_cli.train.logging import RunLog, depth_colour, scalars

REC = {"step": 5, "epoch": 0, "lr": 1e-4, "loss": 0.3, "photo": 0.2, "photo_bwd": 0.1, "smooth": 0.05,
       "consist": 0.01, "img_per_s": 12.0, "skipped_steps": 0, "empty_steps": 0, "nonfinite_steps": 0,
       "data_wait": 0.02}
VAL = {"step": 5, "epoch": 0, "val": {"metrics": {"abs_rel": 0.2, "rmse": 4.0, "a1": 0.7},
                                      "best_constant": {"abs_rel": 0.4}, "n_images": 3}}


def test_scalars_of_a_record():
    s = scalars(REC)
    assert s["train/loss"] == 0.3 and s["train/lr"] == 1e-4 and s["train/consist"] == 0.01
    assert s["train/data_wait"] == 0.02 and len(s) == 11
    assert scalars(VAL) == {"val/abs_rel": 0.2, "val/rmse": 4.0, "val/a1": 0.7, "val_best_constant/abs_rel": 0.4}
    assert scalars({"step": 1, "note": "x", "loss": float("nan")}) == {}


def test_depth_colour_is_inverse_depth_through_magma():
    import matplotlib

    d = np.array([[1.0, 2.0], [4.0, 8.0]])
    c = depth_colour(d)
    assert c.shape == (3, 2, 2) and c.dtype == np.float32
    near, far = matplotlib.colormaps["magma"](1.0)[:3], matplotlib.colormaps["magma"](0.0)[:3]
    np.testing.assert_allclose(c[:, 0, 0], near, atol=0.02)  # 1 m: the brightest colour
    np.testing.assert_allclose(c[:, 1, 1], far, atol=0.02)


def test_metrics_jsonl_and_tensorboard(tmp_path):
    pytest.importorskip("tensorboard")
    from tensorboard.backend.event_processing.event_accumulator import EventAccumulator

    log = RunLog(tmp_path)
    for step in (1, 2, 3, 4):
        log.write({**REC, "step": step, "loss": 1.0 / step})
    log.write({**VAL, "step": 2})
    log.images(2, torch.rand(3, 8, 12), torch.full((1, 8, 12), 5.0), torch.rand(3, 8, 12))
    log.close()
    lines = [json.loads(x) for x in (tmp_path / "metrics.jsonl").read_text().splitlines()]
    assert [r["step"] for r in lines] == [1, 2, 3, 4, 2] and lines[-1]["val"]["metrics"]["abs_rel"] == 0.2
    # TensorBoard reads a folder's event files in name order (events.out.tfevents.<seconds>.<host>.<pid>.<n>):
    # date the first run's a second earlier, as a run resumed later is, whatever <n> this process is at
    for f in (tmp_path / "tb").glob("events.out.tfevents.*"):
        parts = f.name.split(".")
        parts[3] = str(int(parts[3]) - 1)
        f.rename(f.with_name(".".join(parts)))
    # resumed from step 2: the events after it are dropped (the trainer truncates metrics.jsonl), new ones kept
    log = RunLog(tmp_path, purge_step=3)
    log.write({**REC, "step": 3, "loss": 7.0})
    log.close()
    acc = EventAccumulator(str(tmp_path / "tb"), size_guidance={"scalars": 0, "images": 0})
    acc.Reload()
    tags = acc.Tags()
    assert {"train/loss", "train/lr", "train/photo", "train/photo_bwd", "train/smooth", "train/consist",
            "val/abs_rel", "val/rmse", "val/a1"} <= set(tags["scalars"])
    assert set(tags["images"]) == {"samples/input", "samples/depth", "samples/reconstruction"}
    loss = [(e.step, e.value) for e in acc.Scalars("train/loss")]
    assert loss == [(1, 1.0), (2, 0.5), (3, 7.0)]
    assert [(e.step, round(e.value, 6)) for e in acc.Scalars("val/abs_rel")] == [(2, 0.2)]


def test_other_ranks_write_nothing(tmp_path):
    log = RunLog(tmp_path, main=False)
    log.write(REC)
    log.close()
    assert not (tmp_path / "metrics.jsonl").exists() and not (tmp_path / "tb").exists()
