"""``urdn train`` end to end on a tiny ``urdn synth`` KITTI-raw dataset: train, resume, predict."""

from __future__ import annotations

import json
import os

import pytest
import tomllib
import torch
from typer.testing import CliRunner

from urdn_cli.cli.main import app
from urdn_cli.data.synthetic.writer import SynthOptions, synthesize
from urdn_cli.nets import load_predictor


@pytest.fixture(scope="module")
def kitti_tiny(tmp_path_factory):
    out = tmp_path_factory.mktemp("synth_train") / "kitti"
    synthesize(
        SynthOptions(out=out, camera="kitti", size=(174, 64), sequences=3, frames=5, seed=4, lidar_azimuth_step=0.72)
    )
    return out


@pytest.mark.slow  # 30 s measured on the busy 2-core machine
def test_train_resume_and_predict(kitti_tiny, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    run = tmp_path / "run"
    common = [
        "train",
        "--preset",
        "tiny",
        "--data",
        str(kitti_tiny),
        "--run-dir",
        str(run),
        "--set",
        "data.size=96x32",
        "--set",
        "optim.batch_size=2",
        "--set",
        "run.checkpoint_every=1",
    ]
    r = CliRunner().invoke(app, [*common, "--set", "optim.max_steps=2", "--json"])
    assert r.exit_code == 0, r.stderr
    out = json.loads(r.stdout)
    assert out["steps"] == 2 and out["output"] == "depth" and out["size"] == [96, 32]
    assert out["scale_ambiguous"] is False  # the synthetic drives carry odometry (oxts)
    cfg = tomllib.loads((run / "config.toml").read_text())
    assert cfg["data"]["root"] == str(kitti_tiny) and cfg["resolved"]["camera_model"] == "brown_conrady"
    # the LUT baked on first use, under training's own content-keyed name (never the user's table name)
    assert len(list((tmp_path / "luts" / "auto").glob("brown_conrady-96x32-s1-*.h5"))) == 1
    assert not (tmp_path / "luts" / f"{cfg['resolved']['camera_name']}_96x32.h5").exists()
    val = out["validation"]
    assert val is not None and val["quantity"] == "depth" and val["metrics"]["abs_rel"] > 0
    # a second run into the same folder without --resume is refused, nothing touched
    before = (run / "checkpoints" / "last.pt").stat().st_mtime_ns
    r = CliRunner().invoke(app, [*common, "--set", "optim.max_steps=3"])
    assert r.exit_code == 2 and "--resume" in r.stderr
    assert (run / "checkpoints" / "last.pt").stat().st_mtime_ns == before
    # resume carries on to step 3 with the same schedule length; --data spelled another way (relative)
    # is the same run: a run is known by its calibration's content, not the path it was read from
    rel = [os.path.relpath(kitti_tiny, tmp_path) if a == str(kitti_tiny) else a for a in common]
    assert rel != common
    r = CliRunner().invoke(app, [*rel, "--set", "optim.max_steps=3", "--resume", "--json"])
    assert r.exit_code == 0, r.stderr
    assert json.loads(r.stdout)["steps"] == 3
    pred = load_predictor(run / "checkpoints" / "last.pt")
    assert pred.step == 3 and pred.camera.model == "brown_conrady" and pred.size == (96, 32)
    d = pred(torch.rand(1, 3, 32, 96))
    assert d.shape == (1, 1, 32, 96) and torch.isfinite(d).all()
    # human output names the validation numbers
    r = CliRunner().invoke(
        app,
        [
            "train",
            "--preset",
            "tiny",
            "--data",
            str(kitti_tiny),
            "--run-dir",
            str(tmp_path / "run2"),
            "--set",
            "data.size=96x32",
            "--set",
            "optim.batch_size=2",
            "--set",
            "optim.max_steps=1",
            "--quiet",
        ],
    )
    assert r.exit_code == 0, r.stderr
    assert "trained 1 steps" in r.stdout and "no median scaling" in r.stdout


@pytest.mark.slow  # 11 s measured on the busy 2-core machine
def test_woodscape_fisheye_trains_on_distance_and_validates(tmp_path_factory, tmp_path, monkeypatch):
    root = tmp_path_factory.mktemp("synth_train") / "woodscape"
    synthesize(
        SynthOptions(
            out=root, camera="woodscape_fv", size=(160, 121), sequences=3, frames=5, seed=6, lidar_azimuth_step=0.72
        )
    )
    monkeypatch.chdir(tmp_path)
    r = CliRunner().invoke(
        app,
        [
            "train",
            "--preset",
            "tiny",
            "--data",
            str(root),
            "--run-dir",
            str(tmp_path / "r"),
            "--set",
            "data.size=64x64",
            "--set",
            "optim.batch_size=2",
            "--set",
            "optim.max_steps=1",
            "--json",
        ],
    )
    assert r.exit_code == 0, r.stderr
    out = json.loads(r.stdout)
    assert out["output"] == "distance" and out["size"] == [64, 64]
    val = out["validation"]
    assert val is not None and val["quantity"] == "distance" and val["n_images"] >= 1
    assert 0 < val["best_constant"]["abs_rel"] < 1
    ck = torch.load(tmp_path / "r" / "checkpoints" / "last.pt", weights_only=True)
    assert ck["camera"]["model"] == "polynomial"
