"""The training loop on analytic scenes: resume equality, skipped steps, checkpoints, predictor."""

from __future__ import annotations

import json

import pytest
import tomllib
import torch

from tests.analytic import SceneDataset
from urdn_cli.nets import load_predictor
from urdn_cli.train.trainer import Trainer, read_metrics
from urdn_cli.train.training_data import TrainData

from .train_cameras import camera, rect64, tiny_config


def _cam():
    return rect64()


def _cfg(tmp_path, *extra):
    return tiny_config(tmp_path / "luts", *extra)


def _weights(path):
    ck = torch.load(path, map_location="cpu", weights_only=True)
    return ck, {
        **{"d." + k: v for k, v in ck["models"]["depth"].items()},
        **{"p." + k: v for k, v in ck["models"]["pose"].items()},
    }


@pytest.mark.slow  # 35 s measured on the busy 2-core machine
def test_resume_gives_the_same_weights(tmp_path):
    cam = _cam()
    data = TrainData(SceneDataset(cam, n=6, seed=1), cam)  # 3 steps per epoch: the resume is mid-epoch
    a = Trainer(_cfg(tmp_path), tmp_path / "a", data).run()
    assert a["steps"] == 4 and not a["stopped_early"]
    b1 = Trainer(_cfg(tmp_path), tmp_path / "b", data).run(stop_after=2)
    assert b1["stopped_early"] and b1["steps"] == 2
    ck_mid, _ = _weights(tmp_path / "b" / "checkpoints" / "last.pt")
    assert (ck_mid["step"], ck_mid["epoch"], ck_mid["batch_in_epoch"]) == (2, 0, 2)
    b2 = Trainer(_cfg(tmp_path), tmp_path / "b", data, resume=True).run()
    assert b2["steps"] == 4
    cka, wa = _weights(tmp_path / "a" / "checkpoints" / "last.pt")
    ckb, wb = _weights(tmp_path / "b" / "checkpoints" / "last.pt")
    assert wa.keys() == wb.keys()
    for k in wa:
        assert torch.equal(wa[k], wb[k]), k
    assert cka["scheduler"]["last_epoch"] == ckb["scheduler"]["last_epoch"] == 4
    # the metrics log of the resumed run reads as one run: steps 1..4 once each
    steps = [r["step"] for r in read_metrics(tmp_path / "b" / "metrics.jsonl") if "loss" in r]
    assert steps == [1, 2, 3, 4]
    la = [r["loss"] for r in read_metrics(tmp_path / "a" / "metrics.jsonl") if "loss" in r]
    lb = [r["loss"] for r in read_metrics(tmp_path / "b" / "metrics.jsonl") if "loss" in r]
    assert la == lb
    # the checkpoint is what docs/design.md (Checkpoints) promises, and the predictor runs on it
    for k in ("config", "camera", "size", "output", "depth_range", "models", "optimizer"):
        assert k in cka
    assert cka["size"] == [64, 32] and cka["output"] == "depth" and cka["depth_range"] == [0.1, 100.0]
    assert (tmp_path / "a" / "checkpoints" / "epoch_001.pt").is_file()
    pred = load_predictor(tmp_path / "a" / "checkpoints" / "last.pt")
    assert pred.size == (64, 32) and pred.camera == cam and pred.output == "depth"
    img = data.train[0]["color"][1][None]
    d = pred(img)
    assert d.shape == (1, 1, 32, 64) and float(d.min()) >= 0.1 and float(d.max()) <= 100
    with pytest.raises(ValueError, match="64x32"):
        pred(torch.rand(1, 3, 64, 64))
    resolved = tomllib.loads((tmp_path / "a" / "config.toml").read_text())["resolved"]
    assert resolved["scale_ambiguous"] is False and resolved["size"] == [64, 32]


@pytest.mark.slow  # 6 s measured on the busy 2-core machine
def test_zero_displacement_steps_are_skipped_counted_and_stop_the_run(tmp_path):
    """Input with nothing to learn (every step skipped) stops with one line, not exit 0 (issue 14)."""
    from urdn_cli.errors import UserError

    cam = _cam()
    data = TrainData(SceneDataset(cam, n=2, speed=0.0), cam)
    tr = Trainer(_cfg(tmp_path, "max_steps=2"), tmp_path / "r", data)
    with pytest.raises(UserError, match=r"the first 2 training step\(s\) were all skipped \(no pixel passed"):
        tr.run()
    recs = [r for r in read_metrics(tmp_path / "r" / "metrics.jsonl") if "loss" in r]
    assert [r["skipped_steps"] for r in recs] == [1, 2] and [r["empty_steps"] for r in recs] == [1, 2]
    assert all(r["loss"] == 0.0 for r in recs)
    init = Trainer(_cfg(tmp_path), tmp_path / "x", data)._models()[0]
    torch.testing.assert_close(tr.depth.encoder.conv1.weight, init.encoder.conv1.weight)  # never stepped


@pytest.mark.slow  # 11 s measured on the busy 2-core machine
def test_no_odometry_marks_the_run_scale_ambiguous(tmp_path):
    cam = camera("double_sphere")
    data = TrainData(SceneDataset(cam, n=2, odometry=False), cam, val=SceneDataset(cam, n=1, seed=9))
    out = Trainer(_cfg(tmp_path, "max_steps=1", "validate=true"), tmp_path / "r", data).run()
    assert out["scale_ambiguous"] and out["output"] == "distance" and out["skipped_steps"] == 0
    cfg = tomllib.loads((tmp_path / "r" / "config.toml").read_text())
    assert cfg["resolved"]["scale_ambiguous"] is True and cfg["resolved"]["camera_model"] == "double_sphere"
    val = out["validation"]
    assert val["median_scaling"] is False and val["quantity"] == "distance" and val["n_images"] == 1
    assert 0 < val["metrics"]["abs_rel"] and 0 < val["best_constant"]["abs_rel"] < 1
    assert load_predictor(tmp_path / "r" / "checkpoints" / "last.pt").scale_ambiguous
    lines = (tmp_path / "r" / "metrics.jsonl").read_text().splitlines()
    assert any("val" in json.loads(x) for x in lines)


@pytest.mark.slow  # 12 s measured on the busy 2-core machine
def test_native_resolution_scores_each_scale_with_its_own_rays(tmp_path):
    """loss.resolution = native: the table is baked with every scale, scale n is warped with the rays
    of its own size, and the steps train (finite, none skipped); the default stays "full"."""
    import h5py

    from urdn_cli.train.objective import ObjectiveSettings, compute

    cam = _cam()
    data = TrainData(SceneDataset(cam, n=2), cam)
    tr = Trainer(_cfg(tmp_path, "loss.resolution=native", "max_steps=2"), tmp_path / "r", data)
    out = tr.run()
    assert out["steps"] == 2 and out["skipped_steps"] == 0 and out["nonfinite_steps"] == 0
    assert [(g.camera.width, g.camera.height) for g in tr.geoms] == [(64, 32), (32, 16), (16, 8), (8, 4)]
    (table,) = (tmp_path / "luts" / "auto").glob("rectilinear-64x32-s4-*.h5")  # training's own, content-keyed
    with h5py.File(table) as f:
        assert sum(k.startswith("scale_") for k in f) >= 4
    recs = [r for r in read_metrics(tmp_path / "r" / "metrics.jsonl") if "loss" in r]
    assert recs and all(torch.isfinite(torch.tensor(r["loss"])) and r["loss"] > 0 for r in recs)
    # the default, auto: native for fisheye models, full (the paper's way) for the others
    assert _cfg(tmp_path).loss.resolution == "auto"
    assert Trainer(_cfg(tmp_path), tmp_path / "a", data).resolved()["loss_resolution"] == "full"
    fish = camera("polynomial")
    fdata = TrainData(SceneDataset(fish, n=2), fish)
    assert Trainer(_cfg(tmp_path), tmp_path / "b", fdata).resolved()["loss_resolution"] == "native"
    with pytest.raises(ValueError, match="every scale"):
        compute({}, None, None, tr.geoms[0], ObjectiveSettings(resolution="native"), geoms=None)
