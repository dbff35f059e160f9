"""Issue 28's input and help gaps: "did you mean" for camera models, presets, config keys and splits;
Kalibr's and Basalt's model names accepted; ``urdn eval`` prints the best constant and the files it
wrote."""

from __future__ import annotations

import json

import cv2
import numpy as np
import pytest

from tests.hostile.harness import invoke, one_error_line
from urdn_cli.calib import write_camera
from urdn_cli.cameras import Camera
from urdn_cli.cameras.registry import canonical
from urdn_cli.data.layouts import split_lines
from urdn_cli.errors import UserError, did_you_mean
from urdn_cli.train.config import ConfigError, build


@pytest.mark.parametrize("name, model", [
    ("pinhole-equi", "kannala_brandt"), ("pinhole-radtan", "brown_conrady"), ("omni-radtan", "mei"),
    ("ds-none", "double_sphere"), ("eucm-none", "eucm"), ("omni-none", "ucm"),  # Kalibr's --models
    ("kb4", "kannala_brandt"), ("ds", "double_sphere"), ("eucm", "eucm"), ("ucm", "ucm"),  # Basalt's camera_type
    ("pinhole", "rectilinear")])
def test_kalibr_and_basalt_model_names(name, model):
    assert canonical(name) == model


def test_an_unknown_model_names_the_closest_and_every_alias():
    with pytest.raises(ValueError) as e:
        canonical("polynomal")
    msg = str(e.value)
    assert "unknown camera model 'polynomal' (did you mean 'polynomial'?)" in msg
    assert "kannala_brandt (opencv_fisheye, kb4, equidistant, fisheye, pinhole_equi)" in msg
    assert did_you_mean("zzzz", ["tiny", "paper"]) == ""


def test_calib_convert_to_a_misspelt_model_is_one_line(tmp_path):
    f = tmp_path / "c.yaml"
    write_camera(Camera("rectilinear", dict(fx=50.0, fy=50.0, cx=31.5, cy=15.5), 64, 32), f)
    r = invoke("calib", "convert", f, "--to", "kannala_brant", "--out", tmp_path / "o.yaml")
    one_error_line(r, "did you mean 'kannala_brandt'?")
    assert not (tmp_path / "o.yaml").exists()


def test_presets_and_config_keys():
    with pytest.raises(ConfigError, match=r"unknown preset 'tinny' \(did you mean 'tiny'\?\)"):
        build("tinny")
    with pytest.raises(ConfigError, match=r"unknown key 'optim.batch_sise' \(did you mean 'batch_size'\?\)"):
        build("tiny", sets=["optim.batch_sise=3"])
    with pytest.raises(ConfigError, match=r"unknown key 'batch_sise' \(did you mean 'batch_size'\?\)"):
        build("tiny", sets=["batch_sise=3"])
    with pytest.raises(ConfigError, match=r"unknown section 'optm' in 'optm.lr' \(did you mean 'optim'\?\)"):
        build("tiny", sets=["optm.lr=1"])
    with pytest.raises(ConfigError, match=r"got 'distanse' \(did you mean 'distance'\?\)"):
        build("tiny", sets=["model.output=distanse"])
    r = invoke("train", "--preset", "papper")
    one_error_line(r, "--preset must be one of", "(did you mean 'paper'?)")


def test_a_misspelt_split_names_the_closest_and_the_splits_there(tmp_path):
    (tmp_path / "rgb_images").mkdir()  # a WoodScape tree: no default split
    for name in ("eigen", "eigen_zhou"):
        (tmp_path / "splits" / name).mkdir(parents=True)
        (tmp_path / "splits" / name / "train_files.txt").write_text("00001_FV\n")
    with pytest.raises(UserError) as e:
        split_lines(tmp_path, "eigen_zhuo", "train")
    assert str(e.value).endswith("split file not found (split 'eigen_zhuo') (did you mean 'eigen_zhou'?); this "
                                 "dataset's train splits: eigen, eigen_zhou")


def test_eval_prints_the_best_constant_and_the_files_it_wrote(tmp_path, monkeypatch):
    """Ground truth of 10 m and 20 m halves: the best constant (abs rel as Monodepth2 averages it) is
    10 m, scoring 0.25; a prediction of 10 m everywhere scores the same."""
    monkeypatch.chdir(tmp_path)
    root = tmp_path / "rec"
    (root / "images").mkdir(parents=True)
    write_camera(Camera("rectilinear", dict(fx=50.0, fy=50.0, cx=31.5, cy=15.5), 64, 32), root / "calib.yaml")
    gt = np.full((32, 64), 10.0, np.float32)
    gt[:, 32:] = 20.0
    for i in range(4):
        cv2.imwrite(str(root / "images" / f"{i:03d}.png"), np.zeros((32, 64, 3), np.uint8))
        for what in ("dense_depth", "dense_distance"):
            (root / "ground_truth" / what).mkdir(parents=True, exist_ok=True)
            np.save(root / "ground_truth" / what / f"{i:06d}.npy", gt)
    np.save(tmp_path / "pred.npy", np.full((2, 32, 64), 10.0, np.float32))  # frames 1 and 2
    report, rows = tmp_path / "rep.json", tmp_path / "rows.csv"
    r = invoke("eval", "--data", root, "--predictions", tmp_path / "pred.npy", "--gt", "dense", "--report", report,
               "--per-image", rows)
    assert r.exit_code == 0, r.stderr
    out = " ".join(r.stdout.split())
    assert "best constant: 10.00 m everywhere scores abs rel 0.250, a1 0.500 (the model must beat it)" in out
    # rich wraps a long path anywhere (pytest-xdist's temp paths are longer): compare without whitespace
    assert f"wrote{report},{rows}" in "".join(r.stdout.split())
    rep = json.loads(report.read_text())
    assert rep["metrics"]["abs_rel"] == pytest.approx(0.25) and rows.is_file()
