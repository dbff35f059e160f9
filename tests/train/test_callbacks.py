"""The trainer displays nothing itself: progress and validation reach the caller through callbacks."""

from __future__ import annotations

import io

import pytest
from rich.console import Console

from tests.analytic import SceneDataset
from urdn_cli.cli.train import TrainDisplay
from urdn_cli.train.trainer import Trainer, read_metrics
from urdn_cli.train.training_data import TrainData

from .train_cameras import rect64, tiny_config


@pytest.mark.slow  # ~15 s on a busy 2-core machine (3 steps and a validation)
def test_callbacks_carry_steps_log_records_and_validation(tmp_path, capsys):
    cam = rect64()
    data = TrainData(SceneDataset(cam, n=6), cam, val=SceneDataset(cam, n=1, seed=9))
    cfg = tiny_config(tmp_path / "luts", "max_steps=3", "epochs=1", "log_every=2", "validate=true")
    steps, logs, vals = [], [], []
    out = Trainer(cfg, tmp_path / "r", data, on_step=lambda d, t: steps.append((d, t)), on_log=logs.append,
                  on_validate=lambda v, e: vals.append((v, e))).run()
    assert steps == [(1, 3), (2, 3), (3, 3)]
    # log_every=2 and the schedule's last step: the same records as metrics.jsonl's step lines
    written = [r for r in read_metrics(tmp_path / "r" / "metrics.jsonl") if "loss" in r]
    assert [r["step"] for r in logs] == [2, 3] == [r["step"] for r in written]
    assert logs[0]["loss"] == written[0]["loss"] and {"epoch", "lr", "img_per_s", "photo"} <= set(logs[0])
    assert len(vals) == 1 and vals[0][0] is out["validation"] and vals[0][1] == 1
    captured = capsys.readouterr()
    assert captured.out == "" and captured.err == ""  # the trainer printed nothing

    # urdn train's display draws from exactly these callbacks
    buf = io.StringIO()
    disp = TrainDisplay(Console(file=buf, width=200, force_terminal=False))
    for d, t in steps:
        disp.on_step(d, t)
    for r in logs:
        disp.on_log(r)
    disp.on_validate(*vals[0])
    disp.close()
    text = buf.getvalue()
    assert "3/3" in text and f"loss={logs[-1]['loss']:.4f}" in text
    assert f"val epoch 1: abs_rel {out['validation']['metrics']['abs_rel']:.3f}" in text
