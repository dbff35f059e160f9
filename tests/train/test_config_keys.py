"""Each training config key is declared once (``config.key``): its help, unit and checks are read from
the dataclass field, by validation, ``urdn train --help`` and ``urdn train --show-config``."""

from __future__ import annotations

from dataclasses import fields

import pytest

from urdn_cli.train import config as C


def _all_keys():
    return [(s, f) for s in C.SECTIONS for f in fields(C._CLASSES[s])]


def test_every_key_has_help_and_every_float_key_an_upper_bound():
    keys = _all_keys()
    assert len(keys) == sum(len(fields(getattr(C.TrainConfig(), s))) for s in C.SECTIONS) >= 50
    for s, f in keys:
        assert len(f.metadata["help"]) > 10, f"{s}.{f.name}"
        if f.type == "float":  # finite is not enough: 1e308 must be refused too
            assert f.metadata["le"] is not None or f.metadata["interval"], f"{s}.{f.name}"


def test_the_declared_checks_give_the_messages():
    cases = [
        (("loss", "percentile", 0.0), "loss.percentile must be in (0, 100], got 0.0"),
        (("loss", "percentile", 100.5), "loss.percentile must be in (0, 100], got 100.5"),
        (("loss", "num_scales", 0), "loss.num_scales must be > 0, got 0"),
        (("loss", "num_scales", 5), "loss.num_scales must be 1..4, got 5"),
        (("run", "seed", -1), "run.seed must be >= 0, got -1"),
        (("run", "seed", 2**32), "run.seed must be 0..4294967295, got 4294967296"),
        (("optim", "lr", 11), "optim.lr must be at most 10, got 11.0"),
        (("optim", "final_div_factor", 2e12), "optim.final_div_factor must be at most 1e+12, got 2000000000000.0"),
        (("data", "workers", -2), "data.workers must be >= 0, or -1 for one per core, got -2"),
        (("run", "device", "gpu"), "run.device must be auto, cpu, cuda or cuda:N, got 'gpu'"),
        (("run", "preset", "huge"), "run.preset must be one of paper, tiny, got 'huge'"),
    ]
    for (section, name, value), message in cases:
        with pytest.raises(C.ConfigError) as e:
            C._coerce(section, name, value, "")
        assert str(e.value) == message
    # the edges are accepted, as their types
    assert C._coerce("loss", "percentile", 100, "") == 100.0
    assert C._coerce("run", "seed", 2**32 - 1, "") == 2**32 - 1
    assert C._coerce("data", "workers", -1, "") == -1
    assert C._coerce("loss", "ssim_weight", 1, "") == 1.0


def test_a_key_declared_with_key_is_checked_by_its_metadata():
    meta = C.key(1.0, "a toy key", gt=0, le=2).metadata
    assert C._bounds_problem(meta, 1.5) is None
    assert C._bounds_problem(meta, 0.0) == "must be > 0, got 0.0"
    assert C._bounds_problem(meta, 3.0) == "must be at most 2, got 3.0"
    meta = C.key("a", "a toy choice", choices=("a", "b")).metadata
    assert C._bounds_problem(meta, "c") == "must be one of a, b, got 'c'"


def test_to_dict_holds_plain_values():
    d = C.TrainConfig().to_dict()
    assert list(d) == ["data", "model", "loss", "ablation", "optim", "run"]
    assert d["optim"]["lr"] == 4e-4 and d["loss"]["percentile"] == 95.0 and d["run"]["preset"] == "paper"
    assert list(d["optim"])[:4] == ["lr", "batch_size", "epochs", "max_steps"]


def _show(tmp_path, monkeypatch, *args):
    from typer.testing import CliRunner

    from urdn_cli.cli.main import app

    monkeypatch.chdir(tmp_path)
    (tmp_path / "urdn.toml").write_text("[train.optim]\nepochs = 7\n")
    return CliRunner().invoke(app, ["train", *args, "--show-config"])


def test_show_config_prints_each_key_its_value_source_and_default(tmp_path, monkeypatch):
    r = _show(tmp_path, monkeypatch, "--preset", "tiny", "--set", "optim.lr=1e-3")
    assert r.exit_code == 0, r.output
    lines = r.stdout.splitlines()
    ws = tmp_path / "urdn.toml"
    for line in ("optim.lr = 0.001  # --set, default 0.0004",
                 "optim.batch_size = 4  # preset tiny, default 20",
                 f"optim.epochs = 7  # workspace {ws}, default 20",
                 "run.log_every = 5  # preset tiny, default 10; steps",
                 "run.preset = \"tiny\"  # command line, default \"paper\"",
                 "model.min_depth = 0.1  # default; m",
                 "data.size = \"auto\"  # default"):
        assert line in lines, line
    keys = [x.split(" = ")[0] for x in lines if not x.startswith("#")]
    assert keys == [f"{s}.{f.name}" for s, f in _all_keys()]  # every key, once, in declaration order
    assert lines[lines.index("optim.lr = 0.001  # --set, default 0.0004") - 1] == "# one-cycle peak learning rate"
    assert not (tmp_path / "runs").exists()  # nothing trained, no run folder


def test_show_config_is_toml_that_loads_back_as_the_same_config(tmp_path, monkeypatch):
    r = _show(tmp_path, monkeypatch, "--preset", "tiny", "--set", "loss.resolution=native")
    (tmp_path / "shown.toml").write_text(r.stdout)
    again = C.build(None, {}, tmp_path / "shown.toml")
    ws = {"_path": tmp_path / "urdn.toml", "train": {"optim": {"epochs": 7}}}
    assert again.to_dict() == C.build("tiny", ws, None, ["loss.resolution=native"]).to_dict()
    assert again.optim.epochs == 7 and again.loss.resolution == "native"


def test_show_config_with_a_bad_key_is_one_line(tmp_path, monkeypatch):
    r = _show(tmp_path, monkeypatch, "--set", "optim.lr=0")
    assert r.exit_code == 2 and r.stdout == ""
    assert r.stderr.strip().splitlines() == ["error: --set: optim.lr must be > 0, got 0.0"]


def test_train_help_lists_every_key_with_its_default():
    from typer.testing import CliRunner

    from urdn_cli.cli.main import app

    text = " ".join(CliRunner().invoke(app, ["train", "--help"], terminal_width=400).stdout.split())
    for _, f in _all_keys():
        assert f"{f.name}=" in text, f.name
    for shown in ("lr=0.0004", "batch_size=20", "size=\"auto\"", "output=\"auto\" (auto | depth | distance)",
                  "[ablation] backward_sequence=true", "--show-config"):
        assert shown in text, shown
