"""``RunFolder`` spells a run folder's names once; the trainer writes exactly those names."""

from __future__ import annotations

from pathlib import Path

from urdn_cli.train.run_folder import LAST, MODEL, RunFolder, epoch_name


def test_the_names_of_a_run_folder(tmp_path):
    run = RunFolder(str(tmp_path / "r"))  # a string is taken as a path
    assert run.root == tmp_path / "r"
    assert run.checkpoints == tmp_path / "r" / "checkpoints"
    assert run.last == run.checkpoints / "last.pt" and LAST == "last.pt"
    assert run.model == run.checkpoints / "model.pt" and MODEL == "model.pt"
    assert run.epoch(7) == run.checkpoints / "epoch_007.pt" and epoch_name(123) == "epoch_123.pt"
    assert run.metrics == tmp_path / "r" / "metrics.jsonl"
    assert run.config == tmp_path / "r" / "config.toml"
    assert run.sample(42) == tmp_path / "r" / "samples" / "step_000042.png"
    assert run.tb == tmp_path / "r" / "tb"


def test_epochs_are_listed_oldest_first(tmp_path):
    run = RunFolder(tmp_path)
    assert run.epochs() == []  # no checkpoints folder yet
    run.checkpoints.mkdir()
    for n in (10, 2, 1):
        run.epoch(n).write_bytes(b"")
    run.last.write_bytes(b"")
    assert [p.name for p in run.epochs()] == ["epoch_001.pt", "epoch_002.pt", "epoch_010.pt"]


def test_a_trained_run_holds_the_run_folders_names(tmp_path):
    from tests.analytic import SceneDataset
    from tests.train.train_cameras import rect64, tiny_config
    from urdn_cli.train.trainer import TrainData, Trainer

    cam = rect64()
    cfg = tiny_config(tmp_path / "luts", "max_steps=2", "epochs=1", "sample_every=2", "keep_epochs=0")
    run = RunFolder(tmp_path / "run")
    summary = Trainer(cfg, run.root, TrainData(SceneDataset(cam, n=4, seed=1), cam)).run()
    assert summary["checkpoint"] == str(run.last)
    files = {p.relative_to(run.root) for p in run.root.rglob("*") if p.is_file() and "tb" not in p.parts}
    named = {run.config, run.metrics, run.last, run.model, run.epoch(1), run.sample(1), run.sample(2)}
    assert files == {Path(p).relative_to(run.root) for p in named}, files


def test_the_demo_keeps_model_pt_of_the_run_folder(tmp_path):
    from urdn_cli.demo import keep_what_a_user_needs

    run = RunFolder(tmp_path)
    run.checkpoints.mkdir()
    for p in (run.last, run.model, run.epoch(1)):
        p.write_bytes(b"x")
    assert keep_what_a_user_needs(tmp_path) == run.model
    assert sorted(p.name for p in run.checkpoints.iterdir()) == ["model.pt"]
