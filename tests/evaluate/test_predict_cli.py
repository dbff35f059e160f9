"""``urdn predict``: outputs on disk, calibration-difference warning, bad input."""

import json

import cv2
import numpy as np
import pytest
from typer.testing import CliRunner

from urdn_cli.calib import write_camera
from urdn_cli.cameras import create
from urdn_cli.cameras.catalogue import kitti_raw_camera
from urdn_cli.cli.main import app
from urdn_cli.evaluate.predict import camera_difference

from .checkpoint_fixture import make_checkpoint

KITTI_RAW = dict(kitti_raw_camera().params)  # the lens catalogue's KITTI raw camera 02


@pytest.fixture(scope="module")
def ckpt(tmp_path_factory):
    d = tmp_path_factory.mktemp("ckpt")
    cam = create("brown_conrady", width=1392, height=512, name="kitti_02", **KITTI_RAW)
    return make_checkpoint(d / "last.pt", cam), cam


def _images(folder, n, size=(1392, 512)):
    folder.mkdir(parents=True, exist_ok=True)
    rng = np.random.default_rng(0)
    for i in range(n):
        cv2.imwrite(str(folder / f"{i:010d}.png"), rng.integers(0, 255, (size[1], size[0], 3), dtype=np.uint8))
    return folder


def test_predict_writes_npy_and_png(tmp_path, ckpt):
    path, _ = ckpt
    imgs = _images(tmp_path / "imgs", 3)
    r = CliRunner().invoke(app, ["predict", "--checkpoint", str(path), str(imgs), "--out", str(tmp_path / "o"),
                                 "--batch", "2", "--json"])
    assert r.exit_code == 0, r.stderr
    rep = json.loads(r.stdout)
    assert rep["size"] == [128, 64] and len(rep["files"]) == 3
    for i in range(3):
        d = np.load(tmp_path / "o" / f"{i:010d}_depth.npy")
        assert d.shape == (64, 128) and d.dtype == np.float32
        assert (d >= 0.1).all() and (d <= 100).all()
        png = cv2.imread(str(tmp_path / "o" / f"{i:010d}_depth.png"))
        assert png.shape == (64, 128, 3)
    # batching does not change the numbers
    r1 = CliRunner().invoke(app, ["predict", "--checkpoint", str(path), str(imgs / "0000000001.png"),
                                  "--out", str(tmp_path / "o1")])
    assert r1.exit_code == 0, r1.stderr
    np.testing.assert_allclose(np.load(tmp_path / "o1" / "0000000001_depth.npy"),
                               np.load(tmp_path / "o" / "0000000001_depth.npy"), rtol=1e-5, atol=1e-5)


def test_calibration_difference_warns_by_how_much(tmp_path, ckpt):
    path, cam = ckpt
    imgs = _images(tmp_path / "imgs", 1)
    write_camera(cam, tmp_path / "same.yaml")
    other = cam.with_params(fx=cam.params["fx"] * 1.02, fy=cam.params["fy"] * 1.02)
    write_camera(other, tmp_path / "other.yaml")
    r = CliRunner().invoke(app, ["predict", "--checkpoint", str(path), str(imgs), "--out", str(tmp_path / "o"),
                                 "--calib", str(tmp_path / "same.yaml")])
    assert r.exit_code == 0 and "warning" not in r.stderr
    r = CliRunner().invoke(app, ["predict", "--checkpoint", str(path), str(imgs), "--out", str(tmp_path / "o"),
                                 "--calib", str(tmp_path / "other.yaml"), "--json"])
    assert r.exit_code == 0, r.stderr
    assert "differs from the training camera" in r.stderr and "focal ratio 1.0200" in r.stderr
    diff = json.loads(r.stdout)["calibration_difference"]
    assert diff["focal_ratio"] == pytest.approx(1.02)


def test_camera_difference_pinhole_by_hand():
    a = create("rectilinear", width=100, height=50, fx=100.0, fy=100.0, cx=49.5, cy=24.5)
    b = a.with_params(cx=52.5)  # every pixel moves 3 px right
    d = camera_difference(a, b, step=1)
    assert d["max_px"] == pytest.approx(3.0) and d["mean_px"] == pytest.approx(3.0)
    assert d["focal_ratio"] == 1.0 and d["same_model"]
    b2 = a.with_params(fx=110.0, fy=110.0)  # corner (0, 0): 49.5·0.1 = 4.95, 24.5·0.1 = 2.45 -> 5.523
    assert camera_difference(a, b2, step=1)["max_px"] == pytest.approx(np.hypot(4.95, 2.45))


@pytest.mark.parametrize("case", ["missing", "not_image", "bad_ckpt", "bad_calib"])
def test_bad_input_exits_2_one_line(tmp_path, ckpt, case):
    path, _ = ckpt
    imgs = _images(tmp_path / "imgs", 1)
    args = ["predict", "--checkpoint", str(path), str(imgs), "--out", str(tmp_path / "o")]
    if case == "missing":
        args[3] = str(tmp_path / "nope.png")
        want = "nope.png"
    elif case == "not_image":
        (tmp_path / "a.txt").write_text("x")
        args[3] = str(tmp_path / "a.txt")
        want = "a.txt"
    elif case == "bad_ckpt":
        (tmp_path / "bad.pt").write_bytes(b"garbage")
        args[2] = str(tmp_path / "bad.pt")
        want = "bad.pt"
    else:
        (tmp_path / "c.yaml").write_text("format: urdn-camera/1\nmodel: nope\n")
        args += ["--calib", str(tmp_path / "c.yaml")]
        want = "c.yaml"
    r = CliRunner().invoke(app, args)
    assert r.exit_code == 2
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("error:") and want in lines[0]
    assert not (tmp_path / "o").exists() or not any((tmp_path / "o").iterdir())


def test_the_predict_loop_is_a_library_function(tmp_path, ckpt):
    """``evaluate.predict.predict_images`` is what ``urdn predict`` runs: the same files, the predictor's
    own numbers, and ``advance`` called once per batch."""
    from urdn_cli.evaluate.pipeline import images_to_batch, read_image
    from urdn_cli.evaluate.predict import predict_images
    from urdn_cli.nets import load_predictor

    path, _ = ckpt
    imgs = sorted(_images(tmp_path / "imgs", 3).iterdir())
    pred = load_predictor(path)
    steps = []
    rows = predict_images(pred, imgs, tmp_path / "o", batch=2, advance=steps.append)
    assert steps == [2, 1] and [r["image"] for r in rows] == [str(p) for p in imgs]
    want = pred(images_to_batch([read_image(imgs[2])], pred.size))[0, 0].cpu().numpy()
    got = np.load(tmp_path / "o" / f"{imgs[2].stem}_depth.npy")
    np.testing.assert_allclose(got, want, rtol=1e-5, atol=1e-5)
    assert rows[2]["median"] == pytest.approx(float(np.median(got)))
