"""End to end, as a user runs it: synth → lut bake → train (on that table) → predict → eval, through the CLI."""

from __future__ import annotations

import hashlib
import json

import numpy as np
import pytest
import tomllib
from typer.testing import CliRunner

from urdn_cli.cli.main import app

runner = CliRunner()


def run(*args: str):
    res = runner.invoke(app, [str(a) for a in args])
    assert res.exit_code == 0, f"urdn {' '.join(map(str, args))}\n{res.output}\n{res.stderr}"
    return res


@pytest.mark.slow  # 20 s measured on the busy 2-core machine
def test_synth_bake_train_predict_eval(tmp_path):
    data = tmp_path / "data"
    run("synth", data, "--camera", "kitti", "--size", "192x64", "--sequences", "3", "--frames", "6",
        "--lidar-step", "0.72", "--seed", "1")
    lut = tmp_path / "lut.h5"
    run("lut", "bake", "--calib", data / "2011_09_26" / "calib_cam_to_cam.txt", "--camera", "02",
        "--size", "96x32", "--out", lut)
    run("lut", "check", lut)
    run_dir = tmp_path / "run"
    res = run("train", "--preset", "tiny", "--data", data, "--run-dir", run_dir, "--quiet", "--json",
              "--set", "data.size=96x32", "--set", "optim.max_steps=6", "--set", "optim.batch_size=2",
              "--set", f"data.luts={tmp_path / 'luts'}", "--set", f"data.lut={lut}", "--set", "run.validate=false")
    summary = json.loads(res.stdout)
    ckpt = run_dir / "checkpoints" / "last.pt"
    assert summary["steps"] == 6 and ckpt.is_file()
    assert (run_dir / "metrics.jsonl").is_file()
    # the run trained on exactly the table baked above: config.toml names it by path and content
    resolved = tomllib.loads((run_dir / "config.toml").read_text())["resolved"]
    assert resolved["tables"] == [{"path": str(lut), "sha256": hashlib.sha256(lut.read_bytes()).hexdigest()}]
    assert not (tmp_path / "luts").exists()  # and baked none of its own
    frames = sorted((data / "2011_09_26").glob("*_extract/image_02/data/*.png"))[:2]
    out = tmp_path / "pred"
    run("predict", "--checkpoint", ckpt, *frames, "--out", out)
    depth = np.load(out / f"{frames[0].stem}_depth.npy")
    assert depth.shape == (32, 96) and np.isfinite(depth).all() and (depth > 0).all()
    res = run("eval", "--split", "eigen", "--data", data, "--checkpoint", ckpt, "--camera", "raw", "--json")
    report = json.loads(res.stdout)
    assert report["n_images"] > 0
    m = report["metrics"]
    assert set(m) == {"abs_rel", "sq_rel", "rmse", "rmse_log", "a1", "a2", "a3"}
    assert all(np.isfinite(v) for v in m.values()) and 0 <= m["a1"] <= m["a2"] <= m["a3"] <= 1
