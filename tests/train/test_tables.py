"""The table a user bakes is the table training uses (issue 17, item 12): ``data.lut`` names it, or it
lies at the workspace's default path ``luts/<camera name>_<W>x<H>.h5``; the run's config.toml names
each table trained on by path and sha256."""

from __future__ import annotations

import dataclasses
import hashlib

import numpy as np
import pytest
import tomllib
import torch

from tests.analytic import SceneDataset
from urdn_cli.cameras import create
from urdn_cli.errors import UserError
from urdn_cli.lut import bake, default_path, save
from urdn_cli.train.trainer import Trainer
from urdn_cli.train.training_data import TrainData

from .train_cameras import rect64, tiny_config


def _sha(path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


def _trainer(tmp_path, *sets, cams=None):
    cam = rect64()
    data = TrainData(SceneDataset(cam, n=2, seed=1), cam, cameras=cams)
    return Trainer(tiny_config(tmp_path / "luts", *sets), tmp_path / "run", data)


def _rotated(lut, degrees: float):
    """``lut`` with every ray turned about the optical axis: still unit vectors of the same calibration
    (so it loads), but not what a bake of that calibration gives."""
    a = np.deg2rad(degrees)
    R = np.array([[np.cos(a), -np.sin(a), 0], [np.sin(a), np.cos(a), 0], [0, 0, 1]], np.float32)
    return dataclasses.replace(lut, rays_list=tuple((r @ R.T).astype(np.float32) for r in lut.rays_list))


def test_data_lut_is_the_table_trained_on(tmp_path):
    table = save(_rotated(bake(rect64(), (64, 32), scales=1), 2.0), tmp_path / "mine.h5")
    tr = _trainer(tmp_path, f'data.lut="{table}"')
    tr._geometry()
    # the geometry holds the file's rays (turned by 2°), not a fresh bake of the calibration
    assert torch.equal(tr.geoms[0].rays, torch.from_numpy(np.asarray(_rotated(bake(rect64(), (64, 32), 1), 2.0)
                                                                     .rays(0))))
    assert not torch.allclose(tr.geoms[0].rays, torch.from_numpy(bake(rect64(), (64, 32), 1).rays(0)), atol=1e-3)
    assert tr.bank.files() == [{"path": str(table), "sha256": _sha(table)}]
    assert tr.resolved()["tables"] == tr.bank.files()
    assert not (tmp_path / "luts").exists()  # nothing of training's own baked


def test_a_table_at_the_default_path_is_used_and_named_in_config_toml(tmp_path):
    user = default_path(rect64(), (64, 32), tmp_path / "luts")
    assert user.name == "rect64_64x32.h5"
    save(_rotated(bake(rect64(), (64, 32), scales=1), -1.0), user)
    tr = _trainer(tmp_path)
    tr._geometry()
    tr._write_config()
    resolved = tomllib.loads((tmp_path / "run" / "config.toml").read_text())["resolved"]
    assert resolved["tables"] == [{"path": str(user), "sha256": _sha(user)}]
    assert not (tmp_path / "luts" / "auto").exists()


def test_without_a_user_table_training_bakes_its_own_and_names_it(tmp_path):
    tr = _trainer(tmp_path)
    tr._geometry()
    (auto,) = (tmp_path / "luts" / "auto").glob("rectilinear-64x32-s1-*.h5")
    assert tr.bank.files() == [{"path": str(auto), "sha256": _sha(auto)}]


def test_a_data_lut_that_does_not_fit_is_one_line(tmp_path):
    missing = tmp_path / "nope.h5"
    with pytest.raises(UserError, match=r"data\.lut: no such table") as e:
        _trainer(tmp_path, f'data.lut="{missing}"').run()
    assert str(missing) in str(e.value) and "\n" not in str(e.value)
    assert not (tmp_path / "run").exists()  # nothing half-written
    other = rect64().scaled(32, 16)  # another size
    wrong = save(bake(other, (32, 16), scales=1), tmp_path / "other.h5")
    with pytest.raises(UserError, match="does not fit the training camera") as e:
        _trainer(tmp_path, f'data.lut="{wrong}"')._geometry()
    assert "\n" not in str(e.value)
    two = [rect64(), create("rectilinear", width=64, height=32, fx=30.0, fy=30.0, cx=31.5, cy=15.5, name="r30")]
    with pytest.raises(UserError, match="data.lut names one table, but the split has 2 calibrations"):
        _trainer(tmp_path, f'data.lut="{wrong}"', cams=two)._geometry()


def test_in_a_workspace_lut_bake_and_train_meet_at_the_default_path(tmp_path, monkeypatch):
    """`urdn lut bake` without --out writes luts/<name>_<W>x<H>.h5 beside urdn.toml; a training in that
    workspace (run from a subfolder) looks for its tables there and trains on that one."""
    from typer.testing import CliRunner

    from urdn_cli import workspace
    from urdn_cli.calib import read_camera, write_camera
    from urdn_cli.cli.main import app
    from urdn_cli.train.config import build

    write_camera(rect64(), tmp_path / "calib.yaml")
    (tmp_path / "urdn.toml").write_text('[workspace]\ncalib = "calib.yaml"\nsize = "64x32"\n')
    (tmp_path / "sub").mkdir()
    monkeypatch.chdir(tmp_path / "sub")
    r = CliRunner().invoke(app, ["lut", "bake", "--scales", "1", "--json"])
    assert r.exit_code == 0, r.stderr
    cam = read_camera(tmp_path / "calib.yaml")
    baked = tmp_path / "luts" / f"{cam.name}_64x32.h5"
    assert baked.is_file()
    cfg = build("tiny", workspace.load(), sets=["validate=false"])
    assert cfg.data.luts == str(tmp_path / "luts")
    tr = Trainer(cfg, tmp_path / "run", TrainData(SceneDataset(cam, n=2, seed=1), cam))
    tr._geometry()
    assert tr.bank.files() == [{"path": str(baked), "sha256": _sha(baked)}]
    # [workspace].luts moves both
    (tmp_path / "urdn.toml").write_text('[workspace]\ncalib = "calib.yaml"\nsize = "64x32"\nluts = "tables"\n')
    assert build("tiny", workspace.load()).data.luts == str(tmp_path / "tables")
