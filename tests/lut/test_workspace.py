"""urdn.toml: find, load (paths resolved), write (merge, relative paths), section, luts folder."""

from __future__ import annotations

from pathlib import Path

import pytest

from urdn_cli import workspace
from urdn_cli.errors import UserError


def test_write_then_load_resolves_relative_paths(tmp_path):
    (tmp_path / "cal.yaml").write_text("x")
    ws = tmp_path / "ws"
    f = workspace.write(ws, {"calib": tmp_path / "cal.yaml", "size": "608x224", "camera": None})
    assert f == ws / "urdn.toml"
    assert 'calib = "../cal.yaml"' in f.read_text() and "camera" not in f.read_text()
    deep = ws / "a" / "b"
    deep.mkdir(parents=True)
    assert workspace.find(deep) == f
    assert workspace.folder(deep) == ws
    data = workspace.load(deep)
    assert data["workspace"]["calib"] == str((tmp_path / "cal.yaml").resolve())
    assert data["_path"] == str(f)
    assert workspace.default("size", None, deep) == "608x224"
    assert workspace.default("size", "640x192", deep) == "640x192"  # a flag wins
    assert workspace.default("data", None, deep) is None


def test_write_merges_and_removes(tmp_path):
    workspace.write(tmp_path, {"size": "608x224", "camera": "02"})
    (tmp_path / "urdn.toml").write_text((tmp_path / "urdn.toml").read_text() + "\n[lut]\nscales = 3\n")
    workspace.write(tmp_path, {"size": "640x192"}, remove=("camera",))
    data = workspace.load(tmp_path)
    assert data["workspace"] == {"size": "640x192"}
    assert workspace.section("lut", tmp_path) == {"scales": 3}
    assert workspace.section("train", tmp_path) == {}


def test_luts_folder(tmp_path):
    assert workspace.luts_folder(tmp_path) == Path("luts")
    workspace.write(tmp_path, {"size": "8x8"})
    assert workspace.luts_folder(tmp_path) == tmp_path.resolve() / "luts"
    workspace.write(tmp_path, {"luts": tmp_path / "tables"})
    assert workspace.luts_folder(tmp_path) == (tmp_path / "tables").resolve()


def test_bad_file_is_a_user_error(tmp_path):
    (tmp_path / "urdn.toml").write_text("[workspace\nsize=")
    with pytest.raises(UserError, match="cannot parse workspace file"):
        workspace.load(tmp_path)
    with pytest.raises(UserError, match="cannot parse"):
        workspace.write(tmp_path, {"size": "8x8"})
    (tmp_path / "urdn.toml").write_text("lut = 3\n")
    with pytest.raises(UserError, match=r"\[lut\] must be a table"):
        workspace.section("lut", tmp_path)
