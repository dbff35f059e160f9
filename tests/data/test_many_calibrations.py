"""Datasets as they ship: many KITTI dates and cameras in one split, WoodScape's (previous, current)
release with four cameras and car-body crops, Monodepth2's real split files, bad input up front."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import numpy as np
import pytest
from typer.testing import CliRunner

from urdn_cli.cli.main import app
from urdn_cli.data import crops as C
from urdn_cli.data import open_dataset, read_split
from urdn_cli.data.synthetic import presets as P
from urdn_cli.data.synthetic.writer import KITTI_DATES, SynthOptions, perturbed_cameras, synthesize
from urdn_cli.errors import UserError

pytestmark = pytest.mark.slow  # module fixtures synthesise 3 dates x 2 cameras and a 4-camera release (~6 s)

REFERENCE = Path(__file__).resolve().parents[3] / "shared" / "reference"


@pytest.fixture(scope="module")
def kitti_dates(tmp_path_factory):
    out = tmp_path_factory.mktemp("synth") / "kitti3"
    synthesize(SynthOptions(out=out, camera="kitti", size=(96, 36), sequences=2, frames=4, seed=2, dates=3,
                            stereo=True, lidar_azimuth_step=1.0))
    return out


@pytest.fixture(scope="module")
def release(tmp_path_factory):
    out = tmp_path_factory.mktemp("synth") / "release"
    synthesize(SynthOptions(out=out, camera="woodscape_fv", layout="woodscape_release", size=(128, 96), sequences=2,
                            frames=2, seed=1, lidar_azimuth_step=1.0))
    return out


def test_three_dates_two_cameras_are_six_calibrations(kitti_dates):
    ds = open_dataset(kitti_dates, "eigen", "train", size=(96, 36))
    assert sorted(ds.cameras) == sorted(f"{d}/{c}/raw" for d in KITTI_DATES[:3] for c in ("02", "03"))
    assert len({c.geometry_sha256() for c in ds.cameras.values()}) == 6
    # names follow the date where cameras would share one (a user's luts/<name>_WxH.h5 is one lens's)
    names = [c.name for c in ds.calibrations]
    assert names[:3] == ["kitti_02_2011_09_26", "kitti_03_2011_09_26", "kitti_02_2011_09_28"]
    calibs = {ds[i]["calib"] for i in range(len(ds))}
    assert calibs == set(range(6))
    for i in range(len(ds)):  # each item's index names its own date and camera
        key = list(ds.cameras)[ds[i]["calib"]]
        date, cam = key.split("/")[:2]
        line = ds[i]["line"]
        assert line.startswith(date) and {"l": "02", "r": "03"}[line[-1]] == cam
    # Monodepth2's layout of split files, both cameras in every split
    zhou = read_split(kitti_dates / "splits" / "eigen_zhou" / "train_files.txt")
    assert {ln.side for ln in zhou} == {"l", "r"} and {ln.folder[:10] for ln in zhou} == set(KITTI_DATES[:3])
    test = read_split(kitti_dates / "splits" / "eigen" / "test_files.txt")
    assert {(ln.folder[:10], ln.side) for ln in test} == {(d, s) for d in KITTI_DATES[:3] for s in "lr"}


def test_other_dates_are_kitti_perturbed_by_a_few_per_cent():
    base = P.KITTI_CAM
    for seed in range(5):
        cams = perturbed_cameras(base, np.random.default_rng(seed))
        for cid in ("02", "03"):
            K0, K1 = np.array(base[cid]["K"]), np.array(cams[cid]["K"])
            rel_f = K1[0] / K0[0] - 1
            assert 0 < abs(rel_f) <= 0.03 and abs(K1[4] / K0[4] - 1 - rel_f) < 0.004
            assert abs(K1[2] - K0[2]) <= 0.015 * base[cid]["S"][0] + 1e-9
            D0, D1 = np.array(base[cid]["D"]), np.array(cams[cid]["D"])
            assert np.all(np.abs(D1 / D0 - 1) <= 0.08 + 1e-6)
        # one rectified camera: P_rect_02 and _03 keep one focal length and the same baseline
        P2, P3 = np.array(cams["02"]["P_rect"]), np.array(cams["03"]["P_rect"])
        assert P2[0] == P3[0] and P2[2] == P3[2]
        b0 = base["03"]["P_rect"][3] / base["03"]["P_rect"][0]
        assert P3[3] / P3[0] == pytest.approx(b0, rel=1e-6)


def test_release_is_pairs_of_four_cameras(release):
    ds = open_dataset(release, "eigen", "train", size=(64, 48))
    assert sorted(k.split("/")[0] for k in ds.cameras) == ["FV", "MVL", "MVR", "RV"]
    item = ds[0]
    assert item["pair"] is True and float(item["displacement"][1]) == 0.0
    assert 0.05 < float(item["displacement"][0]) < 1.0  # one 30 fps frame at urban speed
    assert np.array_equal(item["color"][1].numpy(), item["color"][2].numpy())  # frame t+1 is a copy of t
    # every image has its own calibration JSON; the four lenses are four tables
    assert len(list((release / "calibration_data" / "calibration").glob("*.json"))) == 4 * 4
    assert len({c.geometry_sha256() for c in ds.cameras.values()}) == 4


def test_crop_boxes_shift_the_principal_point(release):
    boxes = "FV=114,110,1176,610 MVL=343,5,1088,411 MVR=185,5,915,425 RV=186,203,1105,630"
    full = open_dataset(release, "eigen", "train", size=(64, 48), crop="none")
    cut = open_dataset(release, "eigen", "train", size=(64, 48), crop=boxes)
    for (kf, a), (kc, b) in zip(full.native_cameras.items(), cut.native_cameras.items(), strict=True):
        assert kf.split("/")[0] == kc.split("/")[0]
        x0, y0, w, h = C.box_for(C.parse_crops(boxes), 0, kc.split("/")[0], (128, 96))
        assert (b.width, b.height) == (w, h)
        assert b.params["cx"] == pytest.approx(a.params["cx"] - x0) and b.params["cy"] == pytest.approx(
            a.params["cy"] - y0)
    # the release's default boxes on a 1280x966 image, PIL's convention (right and bottom exclusive)
    assert C.box_for(C.parse_crops("default"), 12, "FV", (1280, 966)) == (114, 110, 1062, 500)
    assert C.box_for(C.parse_crops("default"), 7000, "RV", (1280, 966)) == (285, 187, 715, 385)
    assert C.box_for(C.parse_crops("default"), 12, "FV", (128, 96)) is None  # synthetic renders: no car body


def test_bad_input_is_one_line_naming_the_file(kitti_dates, release, tmp_path):
    k = tmp_path / "k"
    shutil.copytree(kitti_dates, k)
    (k / "2011_09_28" / "calib_cam_to_cam.txt").unlink()
    with pytest.raises(UserError) as e:
        open_dataset(k, "eigen", "train", size=(96, 36))
    assert str(e.value).startswith(str(k / "2011_09_28" / "calib_cam_to_cam.txt") + ": calibration of date 2011_09_28")
    k2 = tmp_path / "k2"
    shutil.copytree(kitti_dates, k2)
    gone = next((k2 / "2011_09_29" / "2011_09_29_drive_0001_extract" / "image_03" / "data").glob("*.png"))
    gone.unlink()
    with pytest.raises(UserError, match=r"image not found or empty") as e:
        open_dataset(k2, "eigen", "train", size=(96, 36))
    assert str(e.value).startswith(str(gone))
    for folder, what in (("calibration_data/calibration", "calibration"), ("vehicle_data/rgb_images", "vehicle data"),
                         ("vehicle_data/previous_images", "vehicle data")):
        w = tmp_path / folder.replace("/", "_")
        shutil.copytree(release, w)
        (w / folder / "00001_MVR.json").unlink()
        with pytest.raises(UserError) as e:
            open_dataset(w, "eigen", "train", size=(64, 48))
        assert str(e.value).startswith(f"{w / folder / '00001_MVR.json'}: {what} not found")
    with pytest.raises(ValueError, match=r"crop box \(0, 0, 1300, 966\) of Car1 FV is not inside the 1280x966"):
        C.box_for(C.parse_crops("FV=0,0,1300,966"), 3, "FV", (1280, 966))
    with pytest.raises(UserError, match=r"00000_FV.json: crop box"):
        open_dataset(release, "eigen", "train", size=(64, 48), crop="FV=0,0,1300,966")


def test_cli_refuses_a_split_with_a_date_without_calibration_before_training(kitti_dates, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    k = tmp_path / "k"
    shutil.copytree(kitti_dates, k)
    (k / "2011_09_29" / "calib_cam_to_cam.txt").unlink()
    r = CliRunner().invoke(app, ["train", "--preset", "tiny", "--data", str(k), "--run-dir", str(tmp_path / "run"),
                                 "--set", "data.size=96x32"])
    assert r.exit_code == 2
    assert r.stderr.strip().count("\n") == 0 and "2011_09_29/calib_cam_to_cam.txt" in r.stderr
    assert not (tmp_path / "run" / "checkpoints").exists()


@pytest.mark.skipif(not (REFERENCE / "splits" / "eigen_zhou").is_dir(), reason="../shared/reference is absent")
def test_real_eigen_zhou_split_groups_into_ten_calibrations(tmp_path):
    train = read_split(REFERENCE / "splits" / "eigen_zhou" / "train_files.txt")
    val = read_split(REFERENCE / "splits" / "eigen_zhou" / "val_files.txt")
    assert (len(train), len(val)) == (39810, 4424)
    groups = {(ln.folder.split("/")[0], ln.side) for ln in train + val}
    assert len(groups) == 10 and {d for d, _ in groups} == set(KITTI_DATES)
    # a small KITTI tree holding exactly the files a few real lines name opens as a dataset
    picks = []
    for date in KITTI_DATES[:3]:
        for side in "lr":
            picks.append(next(ln for ln in train if ln.folder.startswith(date) and ln.side == side))
    root = _tree_for(tmp_path / "kitti", picks)
    (root / "splits" / "eigen_zhou").mkdir(parents=True)
    lines = (REFERENCE / "splits" / "eigen_zhou" / "train_files.txt").read_text().splitlines()
    chosen = [t for t in lines if any(t.split()[0] == p.folder and int(t.split()[1]) == p.frame
                                      and t.split()[2] == p.side for p in picks)]
    (root / "splits" / "eigen_zhou" / "train_files.txt").write_text("\n".join(chosen) + "\n")
    ds = open_dataset(root, "eigen_zhou", "train", size=(96, 32), raw=False, min_speed=0.0)
    assert len(ds) == 6 and len(ds.cameras) == 6 and not ds.has_odometry
    assert {k.split("/")[1] for k in ds.cameras} == {"02", "03"}
    item = ds[5]
    assert item["color"].shape == (3, 3, 32, 96) and item["calib"] == list(ds.cameras).index(
        ds.samples[5].camera_key)


def _tree_for(root: Path, picks) -> Path:
    """The files the lines ``picks`` name in a KITTI raw tree (rectified _sync images as JPEG copies, the
    way Monodepth2's README suggests; no OXTS; each date's calibration from the reference 2011_09_26 with the
    focal length moved by date)."""
    import cv2

    from urdn_cli.data import kitti_files as KF

    ref = (REFERENCE / "kitti" / "2011_09_26" / "calib_cam_to_cam.txt").read_text()
    img = np.zeros((375, 1242, 3), np.uint8)
    img[::7] = 255
    for n, ln in enumerate(picks):
        date = ln.folder.split("/")[0]
        (root / date).mkdir(parents=True, exist_ok=True)
        text = ref.replace("P_rect_02: 7.215377e+02", f"P_rect_02: {721.5377 + n:e}")
        (root / date / "calib_cam_to_cam.txt").write_text(text)
        sync = root / ln.folder
        cam = {"l": "02", "r": "03"}[ln.side]
        n_frames = ln.frame + 2
        (sync / f"image_{cam}" / "data").mkdir(parents=True, exist_ok=True)
        stamps = [1_317_000_000 * 10**9 + i * 10**8 for i in range(n_frames)]
        KF.write_timestamps(sync / f"image_{cam}" / "timestamps.txt", stamps)
        for f in (ln.frame - 1, ln.frame, ln.frame + 1):
            cv2.imwrite(str(sync / f"image_{cam}" / "data" / f"{f:010d}.jpg"), img)
    return root


def test_vehicle_data_speeds_give_the_displacement(release):
    ds = open_dataset(release, "eigen", "train", size=(64, 48))
    s = ds.samples[0]
    iid = f"{s.line.frame:05d}_{s.line.side}"
    v = [json.loads((release / "vehicle_data" / k / f"{iid}.json").read_text())
         for k in ("previous_images", "rgb_images")]
    want = 0.5 * (v[0]["ego_speed"] + v[1]["ego_speed"]) / 3.6 * (v[1]["timestamp"] - v[0]["timestamp"]) * 1e-6
    assert float(s.displacement[0]) == pytest.approx(want, rel=1e-6)


def test_eval_cuts_ground_truth_to_the_crop():
    from urdn_cli.evaluate.groundtruth import SparseDepth
    from urdn_cli.evaluate.pipeline import crop_sparse

    d = np.zeros((6, 8), np.float32)
    d[1, 2], d[3, 5], d[5, 7], d[0, 0] = 4.0, 7.0, 9.0, 1.0
    m = crop_sparse(SparseDepth.from_dense(d), (2, 1, 4, 3))  # x0=2, y0=1, 4 wide, 3 high
    assert m.shape == (3, 4)
    np.testing.assert_array_equal(m.dense(), d[1:4, 2:6])
