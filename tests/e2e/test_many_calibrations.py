"""Plumbing of many calibrations end to end, as a user runs it: ``urdn synth`` → ``urdn train`` (a few
steps, mixed batches) → ``urdn eval`` with per-calibration metrics; the WoodScape release the same way."""

from __future__ import annotations

import json
import shutil

import pytest
import torch
from typer.testing import CliRunner

from urdn_cli.cli.main import app
from urdn_cli.train.trainer import read_metrics


def _cli(*args):
    r = CliRunner().invoke(app, [str(a) for a in args])
    assert r.exit_code == 0, r.stderr
    return r


@pytest.mark.slow
def test_six_calibrations_train_and_evaluate_per_calibration(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    data = tmp_path / "kitti"
    _cli("synth", data, "--camera", "kitti", "--size", "192x64", "--dates", "3", "--stereo", "--sequences", "2",
         "--frames", "4", "--lidar-step", "1.0", "--json")
    # the dense ground truth removed: validation falls back to each frame's LiDAR
    for d in data.glob("*/*_extract/dense_*"):
        shutil.rmtree(d)
    run = tmp_path / "run"
    r = _cli("train", "--preset", "tiny", "--data", data, "--run-dir", run, "--set", "data.size=96x32",
             "--set", "optim.batch_size=4", "--set", "optim.max_steps=3", "--set", "run.val_max_images=6", "--json")
    out = json.loads(r.stdout)
    assert out["steps"] == 3 and out["skipped_steps"] == 0
    assert out["validation"]["ground_truth"] == "lidar" and out["validation"]["n_images"] == 6
    ck = torch.load(run / "checkpoints" / "last.pt", map_location="cpu", weights_only=True)
    assert len(ck["cameras"]) == 6 and ck["camera"] == ck["cameras"][0]
    assert len({(c["params"]["fx"], c["params"]["k1"]) for c in ck["cameras"]}) == 6
    vals = [rec["val"] for rec in read_metrics(run / "metrics.jsonl") if "val" in rec]
    assert vals and all(v["metrics"]["abs_rel"] > 0 for v in vals)
    r = _cli("eval", "--data", data, "--checkpoint", run / "checkpoints" / "last.pt", "--json",
             "--per-image", tmp_path / "per.csv")
    rep = json.loads(r.stdout)
    by = rep["by_calibration"]
    assert list(by) == [f"{d}/image_{c}" for d in ("2011_09_26", "2011_09_28", "2011_09_29") for c in ("02", "03")]
    assert sum(b["n_images"] for b in by.values()) == rep["n_images"] == 12
    for b in by.values():
        assert 0 < b["best_constant"]["abs_rel"] < 1 and b["metrics"]["abs_rel"] > 0
    # the total is the mean over every image, so the image-weighted mean of the calibrations
    total = sum(b["metrics"]["abs_rel"] * b["n_images"] for b in by.values()) / rep["n_images"]
    assert rep["metrics"]["abs_rel"] == pytest.approx(total, rel=1e-9)
    assert "calibration" in (tmp_path / "per.csv").read_text().splitlines()[0]
    # the table: a row per calibration (with its best constant), then the total
    from rich.console import Console

    from urdn_cli.evaluate.report import table

    con = Console(width=200, record=True)
    con.print(table(rep))
    text = con.export_text()
    for key, b in by.items():
        assert f"{key} ({b['n_images']})" in text and f"{b['best_constant']['abs_rel']:.3f}" in text
    assert "last.pt (all 12)" in text


@pytest.mark.slow
def test_woodscape_release_four_cameras_train_and_evaluate(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    data = tmp_path / "ws"
    _cli("synth", data, "--camera", "woodscape_fv", "--layout", "woodscape_release", "--size", "128x96",
         "--sequences", "3", "--frames", "2", "--lidar-step", "1.0", "--json")
    assert not list(data.glob("rgb_images/*_prev.png")) and len(list(data.glob("previous_images/*.png"))) == 24
    run = tmp_path / "run"
    r = _cli("train", "--preset", "tiny", "--data", data, "--run-dir", run, "--set", "data.size=64x64",
             "--set", "optim.batch_size=4", "--set", "optim.max_steps=2", "--set", "run.val_max_images=4",
             "--set", "data.crop=FV=114,110,1176,610 MVL=343,5,1088,411 MVR=185,5,915,425 RV=186,203,1105,630",
             "--json")
    out = json.loads(r.stdout)
    assert out["steps"] == 2 and out["output"] == "distance" and out["skipped_steps"] == 0
    ck = torch.load(run / "checkpoints" / "last.pt", map_location="cpu", weights_only=True)
    assert sorted(c["name"] for c in ck["cameras"]) == ["FV", "MVL", "MVR", "RV"]
    assert all((c["width"], c["height"]) == (64, 64) for c in ck["cameras"])
    r = _cli("eval", "--data", data, "--checkpoint", run / "checkpoints" / "last.pt", "--json")
    rep = json.loads(r.stdout)
    assert rep["ground_truth"]["value"] == "distance" and rep["max_depth"] == 40.0 and rep["crop"] is None
    assert rep["car_body_crop"] is True  # predicted on the crops it was trained on, scored inside them
    assert list(rep["by_calibration"]) == ["Car1/FV", "Car1/MVL", "Car1/MVR", "Car1/RV"]
    assert rep["n_images"] == 8 and all(b["n_images"] == 2 for b in rep["by_calibration"].values())
