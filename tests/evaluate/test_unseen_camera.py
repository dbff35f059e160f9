"""``urdn predict --calib`` and ``urdn eval --checkpoint`` on a camera the checkpoint never trained on
(a lens of ``urdn synth --lens-zoo``): a camera-conditioned checkpoint runs on that camera's maps (its
table baked under training's content key), a camera-blind one is refused on another lens family (one
line, exit 2, nothing written) unless ``--any-camera``."""

from __future__ import annotations

import csv
import json

import cv2
import numpy as np
import pytest
import torch
from typer.testing import CliRunner

from urdn_cli.calib import read_camera
from urdn_cli.cli.main import app
from urdn_cli.evaluate import pipeline as PL
from urdn_cli.evaluate.pipeline import EvalOptions, images_to_batch, read_image
from urdn_cli.lut import auto_path, get_or_bake
from urdn_cli.nets import load_predictor
from urdn_cli.nets.deploy import ServedCameras

from . import kitti_fixture as K
from .camera_checkpoint import make_camera_checkpoint

pytestmark = pytest.mark.slow  # a three-lens zoo (~5 s) and ResNet-18 checkpoints
SIZE = (64, 32)
OWN, UNSEEN = "lens_01_polynomial", "lens_02_kannala_brandt"


@pytest.fixture(scope="module")
def zoo(tmp_path_factory):
    """A zoo of three lenses (rectilinear, polynomial, Kannala-Brandt at 64x48), and a rays and a blind
    checkpoint trained (by construction) on its polynomial lens."""
    tmp = tmp_path_factory.mktemp("unseen")
    out = tmp / "zoo"
    r = CliRunner().invoke(app, ["synth", str(out), "--lens-zoo", "3", "--size", "64x48", "--sequences", "3",
                                 "--frames", "3", "--seed", "0", "--lidar-step", "0.72"])  # 25 MB written, not 234
    assert r.exit_code == 0, r.output
    own = read_camera(out / "calibrations" / f"{OWN}.yaml")
    return {"tmp": tmp, "zoo": out, "own": own,
            "rays": make_camera_checkpoint(tmp / "rays.pt", own, SIZE, "rays"),
            "blind": make_camera_checkpoint(tmp / "blind.pt", own, SIZE, "none")}


def _calib(z, lens):
    return z["zoo"] / "calibrations" / f"{lens}.yaml"


def _image(z, lens):
    return sorted((z["zoo"] / lens / "rgb_images").iterdir())[0]


def _predict(*args):
    return CliRunner().invoke(app, ["predict", *map(str, args)])


def _one_line(r):
    lines = r.stderr.strip().splitlines()
    assert r.exit_code == 2 and len(lines) == 1 and "Traceback" not in r.stderr, r.stderr
    return lines[0]


def test_predict_on_an_unseen_camera_runs_on_its_maps(zoo, tmp_path):
    img, calib = _image(zoo, UNSEEN), _calib(zoo, UNSEEN)
    luts = tmp_path / "luts"
    r = _predict(img, "--checkpoint", zoo["rays"], "--out", tmp_path / "plain", "--json")
    assert r.exit_code == 0, r.stderr
    plain = np.load(json.loads(r.stdout)["files"][0]["npy"])
    r = _predict(img, "--checkpoint", zoo["rays"], "--calib", calib, "--luts", luts, "--out", tmp_path / "new",
                 "--json")
    assert r.exit_code == 0, r.stderr
    out = json.loads(r.stdout)
    new = np.load(out["files"][0]["npy"])
    # its table is training's, under the content key a run on this lens would bake it under
    cam = read_camera(calib)
    table = auto_path(cam, SIZE, 4, luts)
    assert out["camera_input"] == "rays" and out["camera_tables"] == [str(table)] and table.is_file()
    assert out["warnings"] == [] and "runs on the camera maps of" in r.stderr
    # the maps are really used: another result than on the checkpoint's own camera, and exactly the
    # network on this camera's maps
    assert np.abs(new - plain).max() > 1e-3
    pred = load_predictor(zoo["rays"])
    x = images_to_batch([read_image(img)], SIZE)
    want = pred(x, ServedCameras(pred, luts).maps(cam))[0, 0].numpy()
    np.testing.assert_allclose(new, want, rtol=1e-5, atol=1e-6)
    # the checkpoint's own calibration gives the plain prediction (its bound maps, no table)
    r = _predict(img, "--checkpoint", zoo["rays"], "--calib", _calib(zoo, OWN), "--luts", tmp_path / "l2",
                 "--out", tmp_path / "own", "--json")
    assert r.exit_code == 0, r.stderr
    np.testing.assert_array_equal(np.load(json.loads(r.stdout)["files"][0]["npy"]), plain)
    assert not (tmp_path / "l2").exists()


def test_a_blind_checkpoint_is_refused_on_another_family_unless_any_camera(zoo, tmp_path):
    img, calib = _image(zoo, UNSEEN), _calib(zoo, UNSEEN)
    r = _predict(img, "--checkpoint", zoo["blind"], "--calib", calib, "--out", tmp_path / "o")
    line = _one_line(r)
    assert line.startswith(f"error: {calib}: ") and "cannot serve a kannala_brandt camera" in line
    assert not (tmp_path / "o").exists()
    r = _predict(img, "--checkpoint", zoo["blind"], "--calib", calib, "--out", tmp_path / "o", "--any-camera",
                 "--json")
    assert r.exit_code == 0, r.stderr
    warnings = json.loads(r.stdout)["warnings"]
    assert any("a baseline, not a deployment" in w for w in warnings) and (tmp_path / "o").is_dir()
    # another calibration of its own family: served, with today's warning
    other = tmp_path / "other.yaml"
    own = zoo["own"]
    other.write_text(own.with_params(k1=own.params["k1"] * 1.1).to_yaml())
    r = _predict(_image(zoo, OWN), "--checkpoint", zoo["blind"], "--calib", other, "--out", tmp_path / "p", "--json")
    assert r.exit_code == 0, r.stderr
    warnings = json.loads(r.stdout)["warnings"]
    assert len(warnings) == 1 and "differs from the training camera" in warnings[0]


def _eval(z, ckpt, lens, *args):
    return CliRunner().invoke(app, ["eval", "--checkpoint", str(ckpt), "--data", str(z["zoo"] / lens),
                                    "--split", "eigen", *map(str, args)])


def test_eval_of_a_rays_checkpoint_on_an_unseen_lens_writes_its_report(zoo, tmp_path):
    luts = tmp_path / "luts"
    r = _eval(zoo, zoo["rays"], UNSEEN, "--per-image", tmp_path / "rows.csv", "--report", tmp_path / "rep.json",
              "--luts", luts, "--no-cache")
    assert r.exit_code == 0, r.stderr
    rep = json.loads((tmp_path / "rep.json").read_text())
    rows = list(csv.DictReader((tmp_path / "rows.csv").open()))
    assert rep["evaluated"]["camera_input"] == "rays" and rep["n_images"] == len(rows) >= 1
    assert rep["ground_truth"]["value"] == "distance" and np.isfinite(rep["metrics"]["abs_rel"])
    assert float(rows[0]["abs_rel"]) > 0 and "constant_abs_rel" in rows[0]
    # every frame ran on its own lens's maps (the zoo lens's per-image calibration, one table)
    p = PL.plan(EvalOptions(zoo["zoo"] / UNSEEN, "eigen", checkpoint=zoo["rays"], luts=luts, use_cache=False))
    cam = read_camera(_calib(zoo, UNSEEN))
    lut = get_or_bake(cam, SIZE, scales=4, folder=luts)
    assert list(luts.glob("auto/*.h5")) == [auto_path(cam, SIZE, 4, luts)]
    assert all(torch.equal(p.maps[0][0][0], p.maps[i][0][0]) for i in range(len(p.lines)))
    np.testing.assert_array_equal(p.ray_z[0], np.where(lut.valid(0), lut.rays(0)[..., 2], 0))


def test_eval_of_a_blind_checkpoint_on_another_family_is_refused_unless_any_camera(zoo, tmp_path):
    data = zoo["zoo"] / UNSEEN
    before = sorted(p.name for p in data.iterdir())
    assert ".urdn_cache" not in before
    r = _eval(zoo, zoo["blind"], UNSEEN, "--per-image", tmp_path / "rows.csv", "--report", tmp_path / "rep.json")
    line = _one_line(r)
    assert "cannot serve a kannala_brandt camera" in line and f"{data}/calibration_data/" in line
    assert not any(tmp_path.iterdir()) and sorted(p.name for p in data.iterdir()) == before  # no report, no cache
    r = _eval(zoo, zoo["blind"], UNSEEN, "--per-image", tmp_path / "rows.csv", "--report", tmp_path / "rep.json",
              "--any-camera", "--no-cache")
    assert r.exit_code == 0, r.stderr
    rep = json.loads((tmp_path / "rep.json").read_text())
    assert rep["evaluated"]["any_camera"] is True and rep["evaluated"]["camera_input"] == "none"
    assert any("a baseline, not a deployment" in w for w in rep["warnings"]) and (tmp_path / "rows.csv").is_file()
    # its own family is scored as before (no refusal, no warning about the lens)
    r = _eval(zoo, zoo["blind"], OWN, "--report", tmp_path / "own.json", "--no-cache")
    assert r.exit_code == 0, r.stderr
    assert not any("baseline" in w for w in json.loads((tmp_path / "own.json").read_text())["warnings"])


def test_a_distance_checkpoint_scored_as_depth_uses_r_z_of_the_same_table(zoo, tmp_path):
    """A rays checkpoint (distance) on KITTI raw frames (depth ground truth): each frame runs on the KITTI
    camera's maps, and its depth is the distance × r_z of that camera's table."""
    root = tmp_path / "kitti"
    rng = np.random.default_rng(3)
    K.write_layout(root, [K.street_scan(rng, beams=32, azimuths=400) for _ in range(2)], images=True)
    luts = tmp_path / "luts"
    p = PL.plan(EvalOptions(root, "eigen", checkpoint=zoo["rays"], luts=luts, use_cache=False))
    assert p.gtruth.value == "depth" and p.gtruth.cameras[0].model == "brown_conrady"
    got = list(PL._predictions_from_checkpoint(p.predictor, p.fps, "depth", 2, p.boxes, p.gtruth.cameras, p.maps,
                                               p.ray_z))
    pred = load_predictor(zoo["rays"])
    cam = p.gtruth.cameras[0]
    lut = get_or_bake(cam, SIZE, scales=4, folder=luts)
    rz = np.where(lut.valid(0), lut.rays(0)[..., 2], 0)
    served = ServedCameras(pred, tmp_path / "other")
    for fp, depth in zip(p.fps, got, strict=True):
        img = cv2.cvtColor(cv2.imread(str(fp.image)), cv2.COLOR_BGR2RGB)
        dist = pred(images_to_batch([img], SIZE), served.maps(cam))[0, 0].numpy()
        np.testing.assert_allclose(depth, dist * rz, rtol=1e-5, atol=1e-6)
