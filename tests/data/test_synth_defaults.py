"""`urdn synth` defaults: half the native size, every core, a frames/s readout; the native size on request."""

from __future__ import annotations

import json

import pytest
from typer.testing import CliRunner

from urdn_cli.calib import write_camera
from urdn_cli.cameras import create
from urdn_cli.cli.main import app
from urdn_cli.cli.synth import BUILTIN, resolve_size
from urdn_cli.data.synthetic.parallel import default_threads
from urdn_cli.errors import UserError

SMALL = ["--sequences", "1", "--frames", "3", "--lidar-step", "2.0"]


def test_size_words():
    assert BUILTIN["size"] == "half"
    assert resolve_size("half", "kitti") == (696, 256)
    assert resolve_size("half", "woodscape_fv") == (640, 483)
    assert resolve_size("half", "kitti_rect") == (621, 188)
    assert resolve_size("native", "kitti") is None and resolve_size("NATIVE", "woodscape_fv") is None
    assert resolve_size("96x36", "kitti") == (96, 36)
    with pytest.raises(UserError, match="--size must be WxH"):
        resolve_size("full", "kitti")


def test_default_is_half_the_calibration_on_every_core_and_native_on_request(tmp_path):
    cam = create("double_sphere", width=160, height=100, fx=70.0, fy=70.0, cx=79.5, cy=49.5, xi=-0.2, alpha=0.6)
    calib = write_camera(cam, tmp_path / "ds.yaml")
    r = CliRunner().invoke(app, ["synth", str(tmp_path / "a"), "--camera", str(calib), "--json", *SMALL])
    assert r.exit_code == 0, r.stderr
    s = json.loads(r.stdout)
    assert (s["camera"]["width"], s["camera"]["height"]) == (80, 50)
    assert s["threads"] == default_threads() and s["seconds"] > 0
    r = CliRunner().invoke(app, ["synth", str(tmp_path / "b"), "--camera", str(calib), "--size", "native",
                                 "--threads", "1", *SMALL])
    assert r.exit_code == 0, r.stderr
    assert "double_sphere 160x100" in r.stdout and "frames/s, 1 threads)" in r.stdout


def test_threads_must_be_positive(tmp_path):
    r = CliRunner().invoke(app, ["synth", str(tmp_path / "a"), "--threads", "0", *SMALL])
    assert r.exit_code == 2 and not (tmp_path / "a").exists()
