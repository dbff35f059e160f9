"""`urdn lut bake | info | check` and `urdn init` through the CLI, with urdn.toml precedence."""

from __future__ import annotations

import json
import os

import h5py
import numpy as np
import pytest
from typer.testing import CliRunner

from urdn_cli.calib import write_camera
from urdn_cli.cli.main import app

from .fixtures import kitti02, woodscape_fv

runner = CliRunner()


def urdn(*args: str):
    return runner.invoke(app, list(args), catch_exceptions=False)


def one_line_error(result, code: int = 2) -> str:
    assert result.exit_code == code, (result.exit_code, result.stdout, result.stderr)
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("error: "), result.stderr
    assert "Traceback" not in result.stderr
    return lines[0]


@pytest.fixture()
def ws(tmp_path, monkeypatch):
    """An empty working folder (no urdn.toml above it) with two calibration files."""
    monkeypatch.chdir(tmp_path)
    write_camera(kitti02(), tmp_path / "kitti_02.yaml")
    write_camera(woodscape_fv(), tmp_path / "fv.yaml")
    return tmp_path


def test_bake_json_default_path_and_table(ws):
    r = urdn("lut", "bake", "--calib", "kitti_02.yaml", "--size", "152x56", "--scales", "3", "--json")
    assert r.exit_code == 0, r.stderr
    out = json.loads(r.stdout)
    assert out["path"] == os.path.join("luts", "kitti_02_152x56.h5")
    assert (ws / "luts" / "kitti_02_152x56.h5").is_file()
    assert [s["size"] for s in out["scales"]] == [[152, 56], [76, 28], [38, 14]]
    assert all(s["valid_fraction"] == 1.0 and s["roundtrip_max_px"] < 1e-4 for s in out["scales"])
    assert 40 < out["scales"][0]["max_incidence_deg"] < 50
    # human output: a per-scale table on stdout
    r = urdn("lut", "bake", "--calib", "fv.yaml", "--size", "160x120", "--scales", "2", "--out", "fv.h5")
    assert r.exit_code == 0, r.stderr
    for word in ("scale", "valid", "max incidence", "round trip", "160x120", "80x60", "100.00 %"):
        assert word in r.stdout
    assert (ws / "fv.h5").is_file()


def test_bake_refuses_to_overwrite_without_force(ws):
    r = urdn("lut", "bake", "--calib", "kitti_02.yaml", "--size", "76x28", "--scales", "3", "--out", "a.h5")
    assert r.exit_code == 0, r.stderr
    before = (ws / "a.h5").read_bytes()
    line = one_line_error(urdn("lut", "bake", "--calib", "fv.yaml", "--size", "80x64", "--out", "a.h5"))
    assert "a.h5" in line and "--force" in line
    assert (ws / "a.h5").read_bytes() == before
    r = urdn("lut", "bake", "--calib", "fv.yaml", "--size", "80x64", "--out", "a.h5", "--force")
    assert r.exit_code == 0, r.stderr
    with h5py.File(ws / "a.h5", "r") as f:
        assert f.attrs["model"] == "polynomial"


@pytest.mark.parametrize(
    "args, words",
    [
        (["--size", "608x224"], ["no calibration", "--calib FILE", "urdn init --calib"]),
        (["--calib", "kitti_02.yaml"], ["no size", "--size"]),
        (["--calib", "kitti_02.yaml", "--size", "608by224"], ["--size must be WxH", "608by224"]),
        (["--calib", "kitti_02.yaml", "--size", "610x224"], ["not divisible by 8", "608x224", "616x224"]),
        (["--calib", "kitti_02.yaml", "--size", "1280x966", "--scales", "4"], ["1280x968", "1280x960"]),
        (["--calib", "missing.yaml", "--size", "608x224"], ["missing.yaml"]),
        (["--calib", "junk.yaml", "--size", "608x224"], ["junk.yaml"]),
        (["--calib", "kitti_02.yaml", "--size", "608x224", "--crop", "1,2,3"], ["--crop must be X,Y,W,H"]),
        (["--calib", "kitti_02.yaml", "--size", "608x224", "--crop", "900,0,600,512"], ["--crop", "does not fit"]),
    ],
)
def test_bake_bad_input_exits_2_with_one_line(ws, args, words):
    (ws / "junk.yaml").write_text("::: not yaml [")
    line = one_line_error(urdn("lut", "bake", *args))
    for w in words:
        assert w in line, line
    assert not (ws / "luts").exists() or not any((ws / "luts").iterdir())


def test_info_human_and_json(ws):
    urdn("lut", "bake", "--calib", "kitti_02.yaml", "--size", "152x56", "--scales", "2", "--out", "t.h5",
         "--crop", "96,32,1200,448")
    r = urdn("lut", "info", "t.h5", "--json")
    assert r.exit_code == 0, r.stderr
    d = json.loads(r.stdout)
    assert d["format"] == "urdn-lut/1" and d["model"] == "brown_conrady"
    assert d["calibration_name"] == "kitti_02" and d["calibration_size"] == [1392, 512]
    assert d["size"] == [152, 56] and d["num_scales"] == 2 and d["crop"] == [96, 32, 1200, 448]
    assert d["sha256_ok"] is True and len(d["calibration_sha256"]) == 64
    assert d["params"]["fx"] == pytest.approx(959.791 * 152 / 1200)
    assert [s["size"] for s in d["scales"]] == [[152, 56], [76, 28]]
    r = urdn("lut", "info", "t.h5")
    assert r.exit_code == 0 and "urdn-lut/1" in r.stdout and "76x28" in r.stdout


def test_info_and_check_on_bad_files_exit_2(ws):
    urdn("lut", "bake", "--calib", "kitti_02.yaml", "--size", "76x28", "--scales", "3", "--out", "t.h5")
    data = (ws / "t.h5").read_bytes()
    (ws / "trunc.h5").write_bytes(data[: len(data) // 3])
    with h5py.File(ws / "foreign.h5", "w") as f:
        f["x"] = [1, 2, 3]
    for cmd in ("info", "check"):
        for name in ("trunc.h5", "foreign.h5", "kitti_02.yaml", "nothing.h5"):
            line = one_line_error(urdn("lut", cmd, name))
            assert name in line


def test_check_exit_codes(ws):
    urdn("lut", "bake", "--calib", "kitti_02.yaml", "--size", "152x56", "--scales", "3", "--out", "t.h5")
    r = urdn("lut", "check", "t.h5")
    assert r.exit_code == 0, r.stderr
    assert "ok" in r.stdout and "scale_2/recompute" in r.stdout
    assert urdn("lut", "check", "t.h5", "--calib", "kitti_02.yaml").exit_code == 0
    # another calibration given: exit 1, the failing checks named on stderr
    line = one_line_error(urdn("lut", "check", "t.h5", "--calib", "fv.yaml"), code=1)
    assert "calibration" in line
    r = urdn("lut", "check", "t.h5", "--calib", "fv.yaml", "--json")
    assert r.exit_code == 1
    d = json.loads(r.stdout)
    assert d["ok"] is False and any(c["name"] == "calibration" and not c["ok"] for c in d["checks"])
    # a tampered ray
    with h5py.File(ws / "t.h5", "a") as f:
        f["scale_0/rays"][7, 7] = [0.0, 0.0, 1.0]
    line = one_line_error(urdn("lut", "check", "t.h5"), code=1)
    assert "scale_0/roundtrip" in line and "scale_0/recompute" in line


def test_init_writes_toml_and_bake_needs_nothing_else(ws):
    (ws / "data").mkdir()
    r = urdn("init", "--data", "data", "--calib", "kitti_02.yaml", "--size", "152x56")
    assert r.exit_code == 0, r.stderr
    text = (ws / "urdn.toml").read_text()
    assert 'calib = "kitti_02.yaml"' in text and 'data = "data"' in text and 'size = "152x56"' in text
    sub = ws / "deeper" / "folder"
    sub.mkdir(parents=True)
    os.chdir(sub)  # the workspace file is found in a parent
    r = urdn("lut", "bake", "--json")
    assert r.exit_code == 0, r.stderr
    out = json.loads(r.stdout)
    assert out["path"] == str(ws / "luts" / "kitti_02_152x56.h5")  # luts/ beside urdn.toml
    assert out["num_scales"] == 4 and out["size"] == [152, 56]


def test_precedence_flag_over_toml_over_builtin(ws):
    def baked(*args):
        r = urdn("lut", "bake", "--json", "--force", "--out", "p.h5", *args)
        assert r.exit_code == 0, r.stderr
        return json.loads(r.stdout)

    # built-in: 4 scales, no crop
    assert baked("--calib", "kitti_02.yaml", "--size", "152x56")["num_scales"] == 4
    urdn("init", "--calib", "kitti_02.yaml", "--size", "152x56")
    (ws / "urdn.toml").write_text((ws / "urdn.toml").read_text() + '\n[lut]\nscales = 2\ncrop = "96,32,1200,448"\n')
    out = baked()                                          # urdn.toml
    assert out["num_scales"] == 2 and out["size"] == [152, 56] and out["crop"] == [96, 32, 1200, 448]
    assert out["calibration"] == str(ws / "kitti_02.yaml") and out["model"] == "brown_conrady"
    out = baked("--scales", "3", "--size", "76x28", "--calib", "fv.yaml", "--crop", "0,0,1280,966")  # flags
    assert out["num_scales"] == 3 and out["size"] == [76, 28] and out["model"] == "polynomial"
    assert out["crop"] == [0, 0, 1280, 966]


def test_init_validates_before_writing(ws):
    line = one_line_error(urdn("init", "--data", "nowhere"))
    assert "nowhere" in line
    line = one_line_error(urdn("init", "--calib", "missing.yaml"))
    assert "missing.yaml" in line
    one_line_error(urdn("init", "--size", "big"))
    line = one_line_error(urdn("init", "--camera", "02"))
    assert "--calib" in line
    assert not (ws / "urdn.toml").exists()


def test_init_merges_into_an_existing_file(ws):
    target = ws / "proj"
    assert urdn("init", str(target), "--calib", "kitti_02.yaml", "--size", "608x224").exit_code == 0
    with open(target / "urdn.toml", "a") as f:
        f.write('\n[train]\nepochs = 3\n')
    r = urdn("init", str(target), "--size", "640x192", "--json")
    assert r.exit_code == 0, r.stderr
    d = json.loads(r.stdout)
    assert d["workspace"]["size"] == "640x192"
    assert d["workspace"]["calib"] == str(ws / "kitti_02.yaml")
    text = (target / "urdn.toml").read_text()
    assert 'calib = "../kitti_02.yaml"' in text and "epochs = 3" in text


def test_info_plot_writes_a_png(ws):
    from urdn_cli import lut
    from urdn_cli.lut.plot import incidence_deg

    from .fixtures import folding_kb

    write_camera(folding_kb(), ws / "kb.yaml")
    r = urdn("lut", "bake", "--calib", "kb.yaml", "--size", "160x120", "--scales", "1", "--out", "kb.h5")
    assert r.exit_code == 0, r.stderr
    r = urdn("lut", "info", "kb.h5", "--plot", "kb.png", "--json")
    assert r.exit_code == 0, r.stderr
    assert json.loads(r.stdout)["plot"] == "kb.png"
    assert (ws / "kb.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    theta = incidence_deg(lut.load(ws / "kb.h5"))
    valid = lut.load(ws / "kb.h5").valid(0)
    assert np.isnan(theta[~valid]).all() and np.isfinite(theta[valid]).all() and (~valid).any()
    assert 90 < np.nanmax(theta) < 104.6
    line = one_line_error(urdn("lut", "info", "kb.h5", "--plot", "kb.yaml/x.png"))  # a file as folder
    assert "x.png" in line


def test_cli_modules_import_no_heavy_libraries():
    import subprocess
    import sys

    code = ("import sys, urdn_cli.cli.lut, urdn_cli.cli.init, urdn_cli.workspace; "
            "print(sorted(m for m in ('torch', 'h5py', 'cv2', 'numpy', 'matplotlib') if m in sys.modules))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
    assert out.strip() == "[]"


def test_bad_lut_settings_in_toml_exit_2(ws):
    urdn("init", "--calib", "kitti_02.yaml", "--size", "152x56")
    base = (ws / "urdn.toml").read_text()
    (ws / "urdn.toml").write_text(base + '\n[lut]\nscales = "many"\n')
    line = one_line_error(urdn("lut", "bake"))
    assert "scales" in line and "urdn.toml" in line
    (ws / "urdn.toml").write_text(base + "\n[lut]\ncrop = [96, 32, 1200, 448]\nscales = 1\n")
    r = urdn("lut", "bake", "--json")
    assert r.exit_code == 0, r.stderr
    assert json.loads(r.stdout)["crop"] == [96, 32, 1200, 448]
    (ws / "urdn.toml").write_text(base.replace('"152x56"', "[152, 56]"))
    assert "size in urdn.toml must be WxH" in one_line_error(urdn("lut", "bake", "--force"))
