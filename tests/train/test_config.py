"""Typed config: presets, layering, --set, and the bad-config paths (exit 2 naming the key)."""

from __future__ import annotations

import pytest
from typer.testing import CliRunner

from urdn_cli.cli.main import app
from urdn_cli.train.config import ConfigError, auto_size, build, parse_set, preset


def test_presets_and_layering(tmp_path):
    tiny, paper = preset("tiny"), preset("paper")
    assert (tiny.optim.batch_size, paper.optim.batch_size, paper.optim.epochs) == (4, 20, 20)
    assert tiny.model.encoder_layers == 18 and paper.optim.lr == 4e-4 and paper.loss.ssim_weight == 0.85
    assert paper.loss.smoothness == 1e-3 and paper.loss.consistency == 1e-3 and paper.loss.percentile == 95
    f = tmp_path / "c.toml"
    f.write_text("[optim]\nbatch_size = 6\nlr = 1e-4\n[ablation]\nautomask = false\n")
    ws = {"workspace": {"data": "/data/kitti"}, "train": {"epochs": 3, "optim": {"lr": 2e-4}}}
    cfg = build("tiny", ws, f, ["optim.lr=3e-4", "clipping=false"], {"data": {"root": "/elsewhere"}})
    assert cfg.optim.batch_size == 6 and cfg.optim.epochs == 3 and cfg.optim.lr == 3e-4
    assert cfg.ablation.automask is False and cfg.ablation.clipping is False
    assert cfg.data.root == "/elsewhere" and cfg.run.preset == "tiny"
    assert build(None, ws).data.root == "/data/kitti"
    # a run's resolved config.toml reads back (its [resolved] table is informational)
    again = tmp_path / "again.toml"
    again.write_text(cfg.to_toml({"size": [192, 64], "scale_ambiguous": False}))
    assert build(None, None, again) == cfg


def test_auto_sizes():
    assert auto_size("tiny", 1242, 375) == (192, 64)
    assert auto_size("tiny", 1280, 966) == (128, 96)
    assert auto_size("paper", 1242, 375) == (608, 224) and auto_size("paper", 1280, 966) == (512, 256)


@pytest.mark.parametrize(
    "item,match",
    [
        ("optim.lr=abc", "optim.lr must be float"),
        ("optim.batch_size=0", "optim.batch_size must be > 0"),
        ("optim.batch_size=2.5", "optim.batch_size must be int"),
        ("model.encoder_layers=101", "model.encoder_layers must be one of 18, 34, 50"),
        ("model.output=disparity", "model.output must be one of auto, depth, distance"),
        ("loss.ssim_weight=1.5", r"loss.ssim_weight must be in \[0, 1\]"),
        ("loss.resolution=half", r"loss.resolution must be one of auto, full, native"),
        ("data.size=100x64", "data.size must be multiples of 32"),
        ("ablation.automask=maybe", "ablation.automask must be bool"),
        ("optim.nope=1", "unknown key 'optim.nope'"),
        ("nope=1", "unknown key 'nope'"),
        ("bogus.lr=1", "unknown section 'bogus'"),
        ("lr", "KEY=VALUE"),
        ("model.min_depth=200", "min_depth"),
    ],
)
def test_bad_values_name_the_key(item, match):
    with pytest.raises(ConfigError, match=match):
        build("tiny", sets=[item])


def test_set_parses_toml_literals():
    assert parse_set("optim.lr=1e-4") == {"optim": {"lr": 1e-4}}
    assert parse_set("automask=false") == {"ablation": {"automask": False}}
    assert parse_set("data.size=192x64") == {"data": {"size": "192x64"}}
    assert parse_set('data.split="eigen_zhou"') == {"data": {"split": "eigen_zhou"}}


def test_cli_bad_configs_exit_2(tmp_path):
    runner = CliRunner()
    bad = tmp_path / "bad.toml"
    bad.write_text("[optim]\nbatchsize = 4\n")
    r = runner.invoke(app, ["train", "--config", str(bad), "--data", str(tmp_path)])
    assert r.exit_code == 2 and "optim.batchsize" in r.stderr and "bad.toml" in r.stderr
    assert "Traceback" not in r.stderr and len(r.stderr.strip().splitlines()) == 1
    broken = tmp_path / "broken.toml"
    broken.write_text("[optim\n")
    r = runner.invoke(app, ["train", "--config", str(broken)])
    assert r.exit_code == 2 and "broken.toml" in r.stderr and "cannot parse" in r.stderr
    r = runner.invoke(app, ["train", "--preset", "huge"])
    assert r.exit_code == 2 and "--preset" in r.stderr
    r = runner.invoke(app, ["train", "--set", "optim.lr=-1", "--data", str(tmp_path)])
    assert r.exit_code == 2 and "optim.lr must be > 0" in r.stderr
    r = runner.invoke(app, ["train", "--data", str(tmp_path / "missing")])
    assert r.exit_code == 2 and "missing" in r.stderr and "dataset root not found" in r.stderr
    r = runner.invoke(app, ["train", "--config", str(tmp_path / "nofile.toml")])
    assert r.exit_code == 2 and "nofile.toml" in r.stderr
    assert not (tmp_path / "runs").exists()
