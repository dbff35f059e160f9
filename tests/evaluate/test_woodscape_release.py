"""WoodScape as released: OmniDet's split files read as they ship (``train.txt``, ``val.txt``, ``test.txt``),
a warning when test names are also training names, vehicle data one level down (``vehicle_info``), and
``urdn predict`` / ``urdn eval --checkpoint`` cutting each image to the car-body crop its checkpoint
trained at, per car and camera."""

from __future__ import annotations

import dataclasses
import json
import shutil

import cv2
import numpy as np
import pytest
import torch
from typer.testing import CliRunner

from tests.evaluate.checkpoint_fixture import make_checkpoint
from urdn_cli.cli.main import app
from urdn_cli.data import crops as C
from urdn_cli.data import read_split, split_path
from urdn_cli.data.dataset import open_dataset
from urdn_cli.data.layouts import woodscape as WL
from urdn_cli.nets import load_predictor
from urdn_cli.nets.checkpoint import load_checkpoint

pytestmark = pytest.mark.slow  # the module's release renders in ~3 s

#: FV replaced, the other cameras keep OmniDet's boxes; given boxes apply at any size (data/crops.py)
SPEC = "FV=160,120,1120,846"


@pytest.fixture(scope="module")
def release(tmp_path_factory):
    out = tmp_path_factory.mktemp("ws") / "release"
    r = CliRunner().invoke(app, ["synth", str(out), "--camera", "woodscape_fv", "--layout", "woodscape_release",
                                 "--size", "160x120", "--sequences", "2", "--frames", "2", "--lidar-step", "2"])
    assert r.exit_code == 0, r.stderr
    return out


@pytest.fixture(scope="module")
def ckpt(release, tmp_path_factory):
    """A distance checkpoint that trained at ``SPEC``'s crops (its config's data.crop), 64x32."""
    path = tmp_path_factory.mktemp("ck") / "model.pt"
    cam = WL.calibration_path(release, "00002_FV")
    from urdn_cli.calib import read_camera

    fv = read_camera(cam)
    box = C.box_for(C.parse_crops(SPEC), 2, "FV", (fv.width, fv.height))
    make_checkpoint(path, fv.cropped(*box), size=(64, 32), output="distance")
    ck = load_checkpoint(path)
    cfg = {**ck.config, "data": {**ck.config["data"], "crop": SPEC}}
    dataclasses.replace(ck, config=cfg).save(path)
    return path


def _omnidet(root, overlap: int = 2):
    """OmniDet's files as they ship in <root>/splits/omnidet/: train.txt with ``overlap`` test names in it."""
    d = root / "splits" / "omnidet"
    shutil.rmtree(d, ignore_errors=True)
    d.mkdir(parents=True)
    ev = {k: (root / "splits" / "eigen" / f"{k}_files.txt").read_text().splitlines() for k in ("train", "val", "test")}
    (d / "train.txt").write_text("\n".join(ev["train"] + ev["test"][:overlap]) + "\n")
    (d / "val.txt").write_text("\n".join(ev["val"]) + "\n")
    (d / "test.txt").write_text("\n".join(ev["test"]) + "\n")
    return ev


def _dense(root, split, out):
    lines = read_split(split_path(root, split, "test"))
    np.save(out, np.stack([np.load(WL.frame_paths(root, ln).dense_distance) for ln in lines]).astype(np.float32))
    return out


def test_omnidet_split_files_as_they_ship_and_the_overlap_warning(release, tmp_path):
    ev = _omnidet(release, overlap=2)
    assert split_path(release, "omnidet", "test").name == "test.txt"
    assert split_path(release, "eigen", "test").name == "test_files.txt"  # Monodepth2's name first
    ds = open_dataset(release, "omnidet", "train", size=(64, 32), min_speed=0.0)
    assert len(ds) == len(ev["train"]) + 2
    r = CliRunner().invoke(app, ["eval", "--data", str(release), "--split", "omnidet", "--predictions",
                                 str(_dense(release, "omnidet", tmp_path / "p.npy")), "--gt", "dense", "--json",
                                 "--no-cache"])
    assert r.exit_code == 0, r.stderr
    rep = json.loads(r.stdout)
    assert rep["metrics"]["abs_rel"] == 0 and rep["n_images"] == len(ev["test"])
    warn = [w for w in rep["warnings"] if "also in" in w]
    assert len(warn) == 1 and warn[0].startswith(f"2 of the {len(ev['test'])} test lines")
    assert "not held out" in r.stderr
    _omnidet(release, overlap=0)
    r = CliRunner().invoke(app, ["eval", "--data", str(release), "--split", "omnidet", "--predictions",
                                 str(tmp_path / "p.npy"), "--gt", "dense", "--json", "--no-cache"])
    assert r.exit_code == 0 and not [w for w in json.loads(r.stdout)["warnings"] if "also in" in w]


@pytest.mark.parametrize("variant", ["vehicle_data/vehicle_info", "vehicle_info"])
def test_vehicle_data_one_level_down_is_found(release, tmp_path, variant):
    copy = tmp_path / "r"
    shutil.copytree(release, copy)
    target = copy / variant
    target.mkdir(parents=True, exist_ok=True)
    for sub in ("rgb_images", "previous_images"):
        shutil.move(copy / "vehicle_data" / sub, target / sub)
    if variant == "vehicle_info":
        (copy / "vehicle_data").rmdir()
    assert WL.vehicle_dir(copy) == target
    a = open_dataset(release, "eigen", "train", size=(64, 32), min_speed=0.0)
    b = open_dataset(copy, "eigen", "train", size=(64, 32), min_speed=0.0)
    assert b.has_odometry and len(a) == len(b)
    np.testing.assert_array_equal(np.stack([s.displacement for s in a.samples]),
                                  np.stack([s.displacement for s in b.samples]))
    assert np.isfinite(np.stack([s.displacement for s in b.samples])).all()


def test_predict_cuts_each_image_to_its_checkpoints_crop(release, ckpt, tmp_path):
    imgs = [release / "rgb_images" / "00002_FV.png", release / "rgb_images" / "00002_MVL.png"]
    plain = tmp_path / "frame.png"
    shutil.copy(imgs[0], plain)
    r = CliRunner().invoke(app, ["predict", *map(str, imgs), str(plain), "--checkpoint", str(ckpt),
                                 "--out", str(tmp_path / "o"), "--json"])
    assert r.exit_code == 0, r.stderr
    files = json.loads(r.stdout)["files"]
    # boxes by hand at 160x120 (x' = round(x * 160/1280), y' = round(y * 120/966)): FV 160,120,1120,846 ->
    # 20,15..140,105; MVL keeps OmniDet's 343,5,1088,411 -> 43,1..136,51; a name that is no release id: none
    assert [f["crop"] for f in files] == [[20, 15, 120, 90], [43, 1, 93, 50], None]
    assert "2 WoodScape image(s) cut to the car-body crop" in r.stderr
    pred = load_predictor(ckpt)
    for f, (x0, y0, w, h) in zip(files[:2], ([20, 15, 120, 90], [43, 1, 93, 50]), strict=True):
        img = cv2.cvtColor(cv2.imread(f["image"]), cv2.COLOR_BGR2RGB)[y0:y0 + h, x0:x0 + w]
        x = torch.from_numpy(cv2.resize(img, (64, 32), interpolation=cv2.INTER_AREA)).permute(2, 0, 1)[None] / 255.0
        np.testing.assert_allclose(np.load(f["npy"]), pred(x.float())[0, 0].numpy(), rtol=1e-5, atol=1e-5)
    r = CliRunner().invoke(app, ["predict", str(imgs[0]), "--checkpoint", str(ckpt), "--out", str(tmp_path / "w"),
                                 "--crop", "none", "--json"])
    assert r.exit_code == 0, r.stderr
    whole = json.loads(r.stdout)["files"][0]
    assert whole["crop"] is None and "cut to" not in r.stderr
    # the image's own calibration, compared at its crop, is the training camera: no warning
    r = CliRunner().invoke(app, ["predict", str(imgs[0]), "--checkpoint", str(ckpt), "--out", str(tmp_path / "c"),
                                 "--calib", str(WL.calibration_path(release, "00002_FV")), "--json"])
    assert r.exit_code == 0, r.stderr
    out = json.loads(r.stdout)
    assert out["warnings"] == [] and out["calibration_difference"]["max_px"] < 0.01
    assert not np.allclose(np.load(whole["npy"]), np.load(files[0]["npy"]))


def test_eval_checkpoint_predicts_and_scores_at_the_crop(release, ckpt):
    r = CliRunner().invoke(app, ["eval", "--data", str(release), "--split", "eigen", "--checkpoint", str(ckpt),
                                 "--gt", "dense", "--json", "--no-cache"])
    assert r.exit_code == 0, r.stderr
    rep = json.loads(r.stdout)
    assert rep["car_body_crop"] is True and rep["n_images"] == 8


def test_eval_checkpoint_says_it_scored_at_the_crop(release, ckpt):
    r = CliRunner().invoke(app, ["eval", "--data", str(release), "--split", "eigen", "--checkpoint", str(ckpt),
                                 "--gt", "dense", "--no-cache"])
    assert r.exit_code == 0, r.stderr
    assert "cut to the car-body crop of its car and camera (the checkpoint trained at)" in " ".join(r.stdout.split())
