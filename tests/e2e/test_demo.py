"""``urdn demo``: the first command a newcomer runs."""

from __future__ import annotations

import json

from typer.testing import CliRunner

from urdn_cli.cli.main import app

runner = CliRunner()


def test_demo_bad_input_exits_2(tmp_path):
    res = runner.invoke(app, ["demo", str(tmp_path / "d"), "--camera", "gopro"])
    assert res.exit_code == 2 and "gopro" in res.stderr and len(res.stderr.strip().splitlines()) == 1
    res = runner.invoke(app, ["demo", str(tmp_path / "d"), "--minutes", "0"])
    assert res.exit_code == 2 and "--minutes" in res.stderr


def test_demo_one_camera_writes_a_report(tmp_path):
    out = tmp_path / "demo"
    res = runner.invoke(app, ["demo", str(out), "--camera", "kitti", "--minutes", "0.05", "--sequences", "4",
                              "--frames", "6", "--jobs", "1", "--json"])
    assert res.exit_code == 0, res.output + res.stderr
    summary = json.loads(res.stdout)
    assert summary["report"] == str(out / "report.md")
    m = summary["cameras"][0]["metrics"]
    assert 0 < m["abs_rel"] < 10 and 0 <= m["a1"] <= 1
    text = (out / "report.md").read_text()
    assert "| KITTI-like raw frames" in text and "abs_rel" in text
    # the floor is computed on the same test images and LiDAR points, and the report judges against it
    const = summary["cameras"][0]["best_constant_abs_rel"]
    assert 0 < const < 10
    assert f"against {const:.3f} for the best constant" in text
    for png in ("training_curve.png", "predictions.png", "eval.png"):
        assert (out / "kitti" / png).stat().st_size > 1000
        assert f"kitti/{png}" in text
