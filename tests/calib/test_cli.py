"""`urdn calib show | convert | fit` through typer's CliRunner: output, files, exit codes."""

from __future__ import annotations

import json

import numpy as np
import pytest
from typer.testing import CliRunner

from urdn_cli.calib import read_camera
from urdn_cli.cli.main import app

from .fixtures import BASALT_DS, KALIBR_CAMCHAIN, KITTI_CAM_TO_CAM, WOODSCAPE_FV, write

runner = CliRunner()


def run(*args):
    return runner.invoke(app, ["calib", *map(str, args)])


def test_show_kitti_json(tmp_path):
    p = write(tmp_path, "calib_cam_to_cam.txt", KITTI_CAM_TO_CAM)
    r = run("show", p, "--json")
    assert r.exit_code == 0, r.stderr
    d = json.loads(r.stdout)
    assert d["model"] == "brown_conrady" and d["width"] == 1392 and d["params"]["fx"] == 959.791
    assert 80 < d["hfov_deg"] < 90 and 25 < d["vfov_deg"] < 35
    assert d["source"]["camera"] == "02" and d["source"]["format"] == "kitti"
    r = run("show", p, "--camera", "00", "--rectified")
    assert r.exit_code == 0 and "rectilinear" in r.stdout and "721.5377" in r.stdout


def test_show_woodscape_human(tmp_path):
    r = run("show", write(tmp_path, "fv.json", WOODSCAPE_FV))
    assert r.exit_code == 0
    assert "polynomial" in r.stdout and "1280x966" in r.stdout and "339.749" in r.stdout


def test_convert_writes_fit_block_and_plot(tmp_path):
    src = write(tmp_path, "fv.json", WOODSCAPE_FV)
    out, png = tmp_path / "fv_kb.yaml", tmp_path / "fv_kb.png"
    r = run("convert", src, "--to", "kb4", "--out", out, "--plot", png, "--grid", "16", "--json")
    assert r.exit_code == 0, r.stderr
    rep = json.loads(r.stdout)
    cam = read_camera(out)
    assert cam.model == "kannala_brandt" and cam.fit["source_model"] == "polynomial"
    assert cam.fit["rms_px"] == rep["rms_px"] and rep["coverage"] == 1.0
    assert 0 < rep["rms_px"] < 1 and rep["p99_px"] <= rep["max_px"]
    assert cam.extrinsics["reference"] == "vehicle"  # the extrinsic travels with the conversion
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_convert_human_output_prints_the_report(tmp_path):
    src = write(tmp_path, "calib_cam_to_cam.txt", KITTI_CAM_TO_CAM)
    r = run("convert", src, "--to", "ucm", "--grid", "12", "--out", tmp_path / "k.yaml")
    assert r.exit_code == 0, r.stderr
    assert "rms_px" in r.stdout and "coverage" in r.stdout and "wrote" in r.stdout


def test_convert_format_only_and_same_model(tmp_path):
    src = write(tmp_path, "camchain.yaml", KALIBR_CAMCHAIN)
    r = run("convert", src, "--camera", "cam1", "--format", "colmap")
    assert r.exit_code == 0, r.stderr
    line = [ln for ln in r.stdout.splitlines() if ln.startswith("1 ")][0]
    assert line.split()[1] == "OPENCV" and float(line.split()[6]) == pytest.approx(380.499)
    out = tmp_path / "ds_basalt.json"
    r = run("convert", src, "--to", "double_sphere", "--out", out, "--json")
    assert r.exit_code == 0 and json.loads(r.stdout)["rms_px"] == 0.0
    a, b = read_camera(src), read_camera(out)
    assert b.params == pytest.approx(a.params, rel=1e-15) and "basalt" == b.source["format"]


def test_convert_to_a_format_that_cannot_hold_it_fails_first(tmp_path):
    src = write(tmp_path, "calib.json", BASALT_DS)
    out = tmp_path / "cameras.txt"
    r = run("convert", src, "--to", "eucm", "--out", out)
    assert r.exit_code == 2
    assert "cannot hold a eucm camera; formats that can: native, kalibr, basalt" in r.stderr
    assert not out.exists() and list(tmp_path.iterdir()) == [src]


@pytest.mark.parametrize("args,message", [
    (["convert", "{kitti}", "--to", "fisheye9"], "unknown camera model 'fisheye9'"),
    (["convert", "{kitti}", "--to", "ucm", "--format", "matlab"], "unknown calibration format 'matlab'"),
    (["convert", "{kitti}", "--camera", "07", "--to", "ucm"], "no camera '07'"),
    (["show", "{empty}"], "empty file"),
    (["show", "{garbage}"], "binary data"),
    (["show", "{missing}"], "No such file"),
    (["convert", "{kitti}"], "nothing to do"),
    (["fit", "--points", "{kitti}", "--model", "ucm", "--size", "10x10"], "missing column 'u'"),
    (["fit", "--points", "{pts}", "--model", "ucm", "--size", "10by10"], "--size must be WxH"),
    (["fit", "--points", "{pts}", "--model", "ucm", "--size", "10x10", "--loss", "l3"], "--loss"),
])
def test_bad_input_exits_2_with_one_line(args, message, tmp_path):
    files = {
        "kitti": write(tmp_path, "calib_cam_to_cam.txt", KITTI_CAM_TO_CAM),
        "empty": write(tmp_path, "empty.yaml", ""),
        "missing": tmp_path / "missing.yaml",
        "pts": write(tmp_path, "pts.csv", "u,v,x,y,z\n" + "1,2,0.1,0.2,1\n" * 12),
    }
    (tmp_path / "garbage.bin").write_bytes(np.random.default_rng(0).bytes(500))
    files["garbage"] = tmp_path / "garbage.bin"
    before = set(tmp_path.iterdir())
    r = run(*[a.format(**{k: str(v) for k, v in files.items()}) for a in args])
    assert r.exit_code == 2, (r.stdout, r.stderr)
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("error: ") and message in lines[0], r.stderr
    assert "Traceback" not in r.stderr and set(tmp_path.iterdir()) == before


def test_fit_points_cli(tmp_path):
    cam = read_camera(write(tmp_path, "calib.json", BASALT_DS))
    rng = np.random.default_rng(1)
    uv = np.stack([rng.uniform(0, 751, 300), rng.uniform(0, 479, 300)], -1)
    rays, ok = cam.unproject(uv)
    pts = rays[ok] * rng.uniform(0.5, 20, (ok.sum(), 1))
    rows = "\n".join(",".join(f"{v:.12g}" for v in (*a, *b)) for a, b in zip(uv[ok], pts, strict=True))
    csv = write(tmp_path, "corr.csv", "u,v,x,y,z\n" + rows + "\n")
    out = tmp_path / "fitted.yaml"
    r = run("fit", "--points", csv, "--model", "ds", "--size", "752x480", "--out", out, "--json")
    assert r.exit_code == 0, r.stderr
    rep = json.loads(r.stdout)
    assert rep["rms_px"] < 1e-4 and rep["coverage"] == 1.0
    got = read_camera(out)
    for k, v in cam.params.items():
        assert got.params[k] == pytest.approx(v, rel=1e-5, abs=1e-6), k
