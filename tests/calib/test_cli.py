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


def test_out_into_a_missing_folder_is_exit_2_and_creates_nothing(tmp_path):
    src = write(tmp_path, "calib.json", BASALT_DS)
    for opt in ("--out", "--plot"):
        target = tmp_path / "no" / "such" / ("x.png" if opt == "--plot" else "x.yaml")
        r = run("convert", src, "--to", "eucm", "--grid", "8", opt, target)
        assert r.exit_code == 2 and "does not exist" in r.stderr and r.stderr.count("\n") == 1
        assert not (tmp_path / "no").exists()


def test_same_model_conversion_still_validates_its_options(tmp_path):
    src = write(tmp_path, "calib.json", BASALT_DS)
    for bad in ("-5", "0", "181", "nan"):
        r = run("convert", src, "--to", "ds", "--max-angle", bad)
        assert r.exit_code == 2 and "--max-angle must be in (0, 180]" in r.stderr, (bad, r.stderr)


def test_basalt_writer_invents_no_extrinsic(tmp_path):
    src = write(tmp_path, "camchain.yaml", KALIBR_CAMCHAIN)  # cam0 has no T_cam_imu
    out = tmp_path / "ds.json"
    r = run("convert", src, "--format", "basalt", "--out", out)
    assert r.exit_code == 0, r.stderr
    assert "T_imu_cam" not in json.loads(out.read_text())["value0"]
    assert read_camera(out).extrinsics is None
    fv = write(tmp_path, "fv.json", WOODSCAPE_FV)
    cam = read_camera(fv)
    from dataclasses import replace

    from urdn_cli.calib import render_camera

    assert "extrinsic" not in json.loads(render_camera(replace(cam, extrinsics=None, _cache={}), "woodscape"))


def test_a_round_trip_reports_the_residual_against_the_original(tmp_path):
    src = write(tmp_path, "calib_cam_to_cam.txt", KITTI_CAM_TO_CAM)
    kb = tmp_path / "kb.yaml"
    r = run("convert", src, "--to", "kb4", "--grid", "16", "--out", kb, "--json")
    assert r.exit_code == 0, r.stderr
    first = json.loads(r.stdout)
    assert "origin_rms_px" not in first and first["border_max_px"] >= first["max_px"] * 0.5
    assert first["residuals_over"]["rms_px"] == "uniform pixel grid"
    r = run("convert", kb, "--to", "brown_conrady", "--grid", "16", "--json")
    assert r.exit_code == 0, r.stderr
    back = json.loads(r.stdout)
    assert back["source_model"] == "kannala_brandt" and back["origin_model"] == "brown_conrady"
    # against the intermediate KB4 and against the original KITTI camera: both reported, and different
    assert back["rms_px"] > 0 and back["origin_rms_px"] > 0 and back["origin_rms_px"] != back["rms_px"]
    from urdn_cli.calib.fit import convert, origin_of, residuals, sample_grid, summarise

    orig = read_camera(src)
    again = convert(read_camera(kb), "brown_conrady", nx=16)
    assert origin_of(read_camera(kb)).params == orig.params
    uv, ok, reg = sample_grid(orig, 16, with_regular=True)
    rays, _ = orig.unproject(uv[ok])
    want = summarise(residuals(again.camera, rays, uv[ok])[reg[ok]])
    assert back["origin_rms_px"] == pytest.approx(want["rms_px"], rel=1e-9)
    r = runner.invoke(app, ["calib", "convert", str(kb), "--to", "brown_conrady", "--grid", "16"],
                      env={"COLUMNS": "250"})
    assert r.exit_code == 0 and "origin rms_px" in r.stdout and "border_max_px" in r.stdout
    assert "against the model the source was converted from" in r.stdout


def test_outputs_honour_the_umask(tmp_path):
    import os

    src = write(tmp_path, "fv.json", WOODSCAPE_FV)
    old = os.umask(0o022)
    try:
        r = run("convert", src, "--to", "ucm", "--grid", "8", "--out", tmp_path / "u.yaml", "--plot",
                tmp_path / "u.png")
    finally:
        os.umask(old)
    assert r.exit_code == 0, r.stderr
    for name in ("u.yaml", "u.png"):
        assert (tmp_path / name).stat().st_mode & 0o777 == 0o644, name


def test_convert_json_is_strict_even_with_nan_residuals(tmp_path):
    src = write(tmp_path, "fv.json", WOODSCAPE_FV)
    r = run("convert", src, "--to", "rectilinear", "--grid", "16", "--max-angle", "60", "--json")
    assert r.exit_code == 0, r.stderr
    assert "NaN" not in r.stdout and "Infinity" not in r.stdout
    json.loads(r.stdout, parse_constant=lambda c: (_ for _ in ()).throw(AssertionError(c)))


def test_markup_in_paths_and_names_is_printed_not_interpreted(tmp_path):
    folder = tmp_path / "q[b"
    folder.mkdir()
    text = KALIBR_CAMCHAIN.replace("cam0:", "cam0:\n  note: x").replace("/cam0/image_raw", "/[red]cam0[/x]")
    src = write(folder, "[red]camchain[/x].yaml", text)
    r = runner.invoke(app, ["calib", "show", str(src)], env={"COLUMNS": "400"})
    assert r.exit_code == 0, r.stderr
    assert "q[b/[red]camchain[/x].yaml (kalibr, camera cam0)" in r.stdout
    r = run("convert", src, "--to", "ucm", "--grid", "8", "--out", folder / "[x].yaml")
    assert r.exit_code == 0, r.stderr
