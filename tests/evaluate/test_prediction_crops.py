"""``urdn eval --predictions --crop``: WoodScape predictions made on the car-body crops training uses
are scored inside each line's box, with the ground truth cut to it; without ``--crop`` they are whole images."""

import json

import numpy as np
import pytest
from typer.testing import CliRunner

from urdn_cli import data
from urdn_cli.cli.main import app
from urdn_cli.data import crops as C

#: in WoodScape's 1280×966 pixels (scaled to the synthetic images' size), (left, top, right, bottom)
BOX = "FV=160,120,1120,846"


def _synth(out, camera, size):
    r = CliRunner().invoke(app, ["synth", str(out), "--camera", camera, "--sequences", "2", "--frames", "3",
                                 "--size", size, "--lidar-step", "2", "--json"])
    assert r.exit_code == 0, r.stderr
    return out


@pytest.fixture(scope="module")
def woodscape(tmp_path_factory):
    return _synth(tmp_path_factory.mktemp("s") / "ws", "woodscape_fv", "160x120")


def _eval(*args, code=0):
    r = CliRunner().invoke(app, ["eval", *map(str, args), "--no-cache", "--json"])
    assert r.exit_code == code, r.stderr
    return json.loads(r.stdout) if code == 0 else r.stderr


def _cropped_predictions(root, out):
    """The dense distance of every test line cut to its box: what a model trained on the crops predicts."""
    lines = data.read_split(data.split_path(root, "eigen", "test"))
    crops = C.parse_crops(BOX)
    arrs = []
    for ln in lines:
        d = np.load(data.frame_paths(root, ln).dense_distance)
        x0, y0, w, h = C.box_for(crops, ln.frame, ln.side, (d.shape[1], d.shape[0]))
        arrs.append(d[y0:y0 + h, x0:x0 + w])
    np.savez(out, depth=np.stack(arrs).astype(np.float32))
    return out, arrs[0].shape


def test_predictions_at_the_crop(woodscape, tmp_path):
    pred, shape = _cropped_predictions(woodscape, tmp_path / "p.npz")
    assert shape == (90, 120)  # the box, 960×726 of 1280×966 scaled to 160×120: rows 15..104, columns 20..139
    rep = _eval("--data", woodscape, "--predictions", pred, "--gt", "dense", "--crop", BOX)
    assert rep["car_body_crop"] is True
    assert rep["metrics"]["abs_rel"] == 0 and rep["metrics"]["a1"] == 1
    # the same arrays taken as whole images are stretched over the whole frame: clearly wrong
    whole = _eval("--data", woodscape, "--predictions", pred, "--gt", "dense")
    assert whole["car_body_crop"] is False and whole["metrics"]["abs_rel"] > 0.1
    # LiDAR ground truth, cut to the box, agrees with the dense crop as it does on whole images
    lidar = _eval("--data", woodscape, "--predictions", pred, "--crop", BOX)
    assert lidar["metrics"]["a1"] > 0.8


def test_crop_is_woodscape_only(tmp_path):
    kitti = _synth(tmp_path / "k", "kitti", "96x40")
    lines = data.read_split(data.split_path(kitti, "eigen", "test"))
    np.save(tmp_path / "p.npy", np.ones((len(lines), 40, 96), np.float32))
    err = _eval("--data", kitti, "--predictions", tmp_path / "p.npy", "--crop", BOX, code=2)
    assert "--crop names WoodScape's car-body crops" in err and len(err.strip().splitlines()) == 1
