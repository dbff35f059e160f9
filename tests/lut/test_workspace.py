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


def test_resolve_is_the_one_precedence_flag_then_urdn_toml_then_builtin(tmp_path):
    """``workspace.resolve``: a flag wins, then the command's table, then [workspace] for shared keys,
    then the built-in; a paired key (camera) comes from urdn.toml only with its partner (calib); the
    result says where each value came from."""
    (tmp_path / "urdn.toml").write_text('[workspace]\ncalib = "cal.yaml"\ncamera = "02"\nsize = "608x224"\n'
                                        '[lut]\nscales = 2\n')
    cal = str((tmp_path / "cal.yaml").resolve())
    common = dict(table="lut", builtin={"scales": 4, "crop": None}, shared=("calib", "camera", "size"),
                  paired={"camera": "calib"}, start=tmp_path)
    r = workspace.resolve({"calib": None, "camera": None, "size": None, "scales": None, "crop": None}, **common)
    assert (r["calib"], r["camera"], r["size"], r["scales"], r["crop"]) == (cal, "02", "608x224", 2, None)
    assert r["_from"] == {"calib": "urdn.toml", "camera": "urdn.toml", "size": "urdn.toml", "scales": "urdn.toml",
                          "crop": "default"}
    r = workspace.resolve({"calib": "other.txt", "camera": None, "size": "64x32", "scales": 3, "crop": None},
                          **common)
    assert (r["calib"], r["camera"], r["size"], r["scales"]) == ("other.txt", None, "64x32", 3)
    assert r["_from"]["camera"] == "default"  # urdn.toml's camera 02 is not applied to another file
    # a table that is not a table is one line
    (tmp_path / "urdn.toml").write_text('lut = 3\n')
    with pytest.raises(UserError, match=r"\[lut\] must be a table"):
        workspace.resolve({"scales": None}, "lut", start=tmp_path)
