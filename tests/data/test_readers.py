"""The readers read back what synth wrote (both layouts); timestamps, splits, missing files, static frames."""

from __future__ import annotations

import json
import shutil

import cv2
import numpy as np
import pytest
import torch

from urdn_cli.data import SplitLine, detect_layout, frame_paths, open_dataset, read_split, split_path
from urdn_cli.data import kitti as K
from urdn_cli.data import kitti_files as KF
from urdn_cli.data.augment import monodepth2_jitter
from urdn_cli.data.dataset import load_image
from urdn_cli.data.layouts import kitti_raw as KL
from urdn_cli.data.synthetic import presets as P
from urdn_cli.errors import UserError

from .conftest import KITTI_SIZE, WOODSCAPE_SIZE

DRIVE = "2011_09_26/2011_09_26_drive_0001"


def _rgb(path):
    return cv2.imread(str(path))[..., ::-1].transpose(2, 0, 1).astype(np.float32) / 255


def test_kitti_raw_dataset_reads_back(kitti_root):
    ds = open_dataset(kitti_root, "eigen", "train", size=KITTI_SIZE, raw=True)
    assert detect_layout(kitti_root) == "kitti" and len(ds) == 2 and ds.has_odometry
    # the raw camera is the written brown_conrady at the training size
    expect = P.kitti_raw_camera().scaled(*KITTI_SIZE)
    assert ds.camera.model == "brown_conrady" and (ds.camera.width, ds.camera.height) == KITTI_SIZE
    for k, v in expect.params.items():
        assert ds.camera.params[k] == pytest.approx(v, rel=2e-6, abs=1e-6)
    item = ds[0]
    assert item["line"] == f"{DRIVE}_sync 0000000001 l" and item["index"] == 0
    assert item["color"].shape == (3, 3, KITTI_SIZE[1], KITTI_SIZE[0]) and item["color"].dtype == torch.float32
    # frames t-1, t, t+1 are extract frames 1, 2, 3 (extract starts one frame earlier)
    for k in range(3):
        np.testing.assert_array_equal(item["color"][k].numpy(),
                                      _rgb(kitti_root / f"{DRIVE}_extract/image_02/data/{k + 1:010d}.png"))
    assert torch.equal(item["color_aug"], item["color"])
    assert torch.equal(item["mask"], torch.ones(1, KITTI_SIZE[1], KITTI_SIZE[0]))
    # displacement: mean of the two OXTS speeds × Δt, equal to the distance between the OXTS poses
    ts, rec = KL.read_drive_oxts(kitti_root / f"{DRIVE}_sync")
    np.testing.assert_allclose(item["displacement"].numpy(),
                               [0.5 * (rec[0, 8] + rec[1, 8]) * (ts[1] - ts[0]),
                                0.5 * (rec[1, 8] + rec[2, 8]) * (ts[2] - ts[1])], rtol=1e-5)
    poses = KF.oxts_poses(rec)
    chords = np.linalg.norm(np.diff(poses[:3, :3, 3], axis=0), axis=1)
    np.testing.assert_allclose(item["displacement"].numpy(), chords, rtol=2e-3)


def test_kitti_rectified_dataset_reads_back(kitti_root):
    size = (160, 48)
    ds = open_dataset(kitti_root, "eigen", "val", size=size, raw=False)
    assert ds.camera.model == "rectilinear" and (ds.camera.width, ds.camera.height) == size
    date = kitti_root / "2011_09_26"
    from urdn_cli.calib.kitti import read_kitti_calib

    Prect = read_kitti_calib(date / "calib_cam_to_cam.txt")["P_rect_02"]
    S = read_kitti_calib(date / "calib_cam_to_cam.txt")["S_rect_02"]
    assert ds.camera.params["fx"] == pytest.approx(Prect[0] * size[0] / S[0], rel=1e-6)
    assert ds.camera.params["cx"] == pytest.approx((Prect[2] + 0.5) * size[0] / S[0] - 0.5, rel=1e-6)
    item = ds[1]
    line = read_split(split_path(kitti_root, "eigen", "val"))[1]
    expect = load_image(kitti_root / f"{line.folder}/image_02/data/{line.frame:010d}.png", size)
    np.testing.assert_array_equal(item["color"][1].numpy(), expect)
    # the file is read at its own size and resized with INTER_AREA (the pixel-centre rule)
    full = cv2.imread(str(kitti_root / f"{line.folder}/image_02/data/{line.frame:010d}.png"))
    assert (full.shape[1], full.shape[0]) == (int(S[0]), int(S[1]))


def test_frame_paths_kitti(kitti_root):
    line = SplitLine(f"{DRIVE}_sync", 2, "l")
    raw = frame_paths(kitti_root, line, raw=True)
    rect = frame_paths(kitti_root, line, raw=False)
    assert raw.image == kitti_root / f"{DRIVE}_extract/image_02/data/0000000003.png"
    assert raw.dense_depth == kitti_root / f"{DRIVE}_extract/dense_depth/image_02/0000000003.npy"
    assert rect.image == kitti_root / f"{DRIVE}_sync/image_02/data/0000000002.png"
    assert rect.dense_distance == kitti_root / f"{DRIVE}_sync/dense_distance/image_02/0000000002.npy"
    assert raw.velodyne == rect.velodyne == kitti_root / f"{DRIVE}_sync/velodyne_points/data/0000000002.bin"
    # the sync frame's rectified map either way (urdn eval lifts it into the raw camera)
    png_path = kitti_root / f"{DRIVE}_sync/proj_depth/groundtruth/image_02/0000000002.png"
    assert raw.improved_gt == rect.improved_gt == png_path
    assert raw.calib_dir == kitti_root / "2011_09_26" and raw.camera_id == "02"
    # improved GT PNG: uint16, depth·256, equal to the dense depth where it is set
    png = cv2.imread(str(rect.improved_gt), cv2.IMREAD_UNCHANGED)
    dense = np.load(rect.dense_depth)
    assert png.dtype == np.uint16
    set_ = png > 0
    np.testing.assert_allclose(png[set_] / 256.0, dense[set_], atol=1 / 512 + 1e-6)
    for p in (raw.image, raw.velodyne, raw.dense_depth, raw.dense_distance, rect.image):
        assert p.is_file()


def test_woodscape_dataset_reads_back(woodscape_root):
    ds = open_dataset(woodscape_root, "eigen", "train", size=WOODSCAPE_SIZE)
    assert detect_layout(woodscape_root) == "woodscape" and len(ds) == 2
    expect = P.woodscape_camera().scaled(*WOODSCAPE_SIZE)
    assert ds.camera.model == "polynomial"
    for k, v in expect.params.items():
        assert ds.camera.params[k] == pytest.approx(v, rel=1e-9, abs=1e-9)
    item = ds[0]
    assert item["line"] == "00001_FV"
    root = woodscape_root
    np.testing.assert_array_equal(item["color"][0].numpy(), _rgb(root / "previous_images/00001_FV_prev.png"))
    np.testing.assert_array_equal(item["color"][1].numpy(), _rgb(root / "rgb_images/00001_FV.png"))
    np.testing.assert_array_equal(item["color"][2].numpy(), _rgb(root / "rgb_images/00002_FV.png"))
    # the previous image of id k is the picture of id k-1
    np.testing.assert_array_equal(_rgb(root / "previous_images/00001_FV_prev.png"),
                                  _rgb(root / "rgb_images/00000_FV.png"))
    v = [json.loads((root / f"vehicle_data/{d}/{i}_FV.json").read_text())
         for d, i in (("previous_images", "00001"), ("rgb_images", "00001"), ("rgb_images", "00002"))]
    d0 = 0.5 * (v[0]["ego_speed"] + v[1]["ego_speed"]) / 3.6 * (v[1]["timestamp"] - v[0]["timestamp"]) / 1e6
    d1 = 0.5 * (v[1]["ego_speed"] + v[2]["ego_speed"]) / 3.6 * (v[2]["timestamp"] - v[1]["timestamp"]) / 1e6
    np.testing.assert_allclose(item["displacement"].numpy(), [d0, d1], rtol=1e-6)
    assert 0.1 < d0 < 0.5  # 3-15 m/s at WoodScape's 30 fps
    assert 0.030 < (v[1]["timestamp"] - v[0]["timestamp"]) / 1e6 < 0.037
    fp = frame_paths(root, read_split(split_path(root, "eigen", "test"))[0])
    assert fp.camera_id == "FV" and fp.calib_dir.suffix == ".json" and fp.velodyne.is_file()
    assert fp.dense_depth.is_file() and fp.dense_distance.is_file()


def test_woodscape_calibration_json_has_the_reference_layout(woodscape_root):
    d = json.loads((woodscape_root / "calibration_data/calibration/00000_FV.json").read_text())
    assert set(d) == {"extrinsic", "intrinsic", "name"} and d["name"] == "FV"
    assert d["extrinsic"]["quaternion"] == P.WOODSCAPE_FV["quaternion"]
    assert set(d["intrinsic"]) == {"aspect_ratio", "cx_offset", "cy_offset", "height", "k1", "k2", "k3", "k4",
                                   "model", "poly_order", "width"}
    assert d["intrinsic"]["model"] == "radial_poly" and d["intrinsic"]["width"] == 320.0
    # scaled by 1/4: k1 339.749/4, principal point offset (3.942 + 0.5)/4 − 0.5 + ... (pixel-centre rule)
    assert d["intrinsic"]["k1"] == pytest.approx(339.749 / 4)
    cx = (640 - 0.5 + 3.942 + 0.5) / 4 - 0.5
    assert d["intrinsic"]["cx_offset"] == pytest.approx(cx - (160 - 0.5))


def test_timestamp_association_picks_the_right_frames():
    sync = np.array([0.0, 0.1, 0.2, 0.3]) + 1000.0
    # extract: one extra frame first and last, 1–6 ms later, and out of order in the file
    extract = np.array([-0.1 + 0.004, 0.0 + 0.001, 0.1 + 0.006, 0.2 + 0.002, 0.3 + 0.005, 0.4 + 0.003]) + 1000.0
    perm = np.array([3, 0, 5, 1, 4, 2])
    got = K.match_timestamps(sync, extract[perm])
    np.testing.assert_array_equal(perm[got], [1, 2, 3, 4])
    # a sync frame with no exposure within half a frame gets -1
    np.testing.assert_array_equal(K.match_timestamps(np.array([1000.55 + 0.2]), extract), [-1])


def test_extract_frames_matched_by_timestamp(kitti_root):
    ts = K.timestamps(kitti_root / f"{DRIVE}_sync/image_02/timestamps.txt")
    te = K.timestamps(kitti_root / f"{DRIVE}_extract/image_02/timestamps.txt")
    assert len(te) == len(ts) + 2
    assert ((te[1:-1] - ts) > 0.0009).all() and ((te[1:-1] - ts) < 0.0061).all()  # offset clocks
    for f in range(len(ts)):
        assert KL.extract_frame(kitti_root, f"{DRIVE}_sync", "02", f) == f + 1


def test_kitti_timestamp_text_round_trip():
    text = "2011-09-26 13:02:25.964389445"
    ns = KF.parse_timestamp(text)
    assert KF.format_timestamp(ns) == text
    assert ns % 1_000_000_000 == 964389445
    with pytest.raises(ValueError):
        KF.parse_timestamp("2011-09-26 13:02:25,9")


def test_oxts_files_have_30_fields_with_velocities_at_8_to_10(kitti_root):
    rec = KF.read_oxts(kitti_root / f"{DRIVE}_sync/oxts/data/0000000000.txt")
    assert rec.shape == (30,)
    assert 3 <= rec[8] <= 15 and rec[9] == 0 and rec[10] == 0
    assert rec[0] == pytest.approx(49.0112, abs=1e-3) and rec[1] == pytest.approx(8.4229, abs=1e-3)
    assert np.hypot(rec[6], rec[7]) == pytest.approx(rec[8], rel=1e-12)  # vn, ve
    assert (kitti_root / f"{DRIVE}_sync/oxts/dataformat.txt").read_text().splitlines()[8].startswith("vf:")


def test_read_split_formats(tmp_path):
    p = tmp_path / "s.txt"
    p.write_text("2011_09_26/2011_09_26_drive_0002_sync 0000000069 l\n2011_10_03/2011_10_03_drive_0034_sync 3155 r\n\n"
                 "00012_FV\n00013_MVL\n")
    lines = read_split(p)
    assert lines == [SplitLine("2011_09_26/2011_09_26_drive_0002_sync", 69, "l"),
                     SplitLine("2011_10_03/2011_10_03_drive_0034_sync", 3155, "r"),
                     SplitLine("", 12, "FV"), SplitLine("", 13, "MVL")]
    assert str(lines[0]) == "2011_09_26/2011_09_26_drive_0002_sync 0000000069 l" and str(lines[2]) == "00012_FV"
    p.write_text("2011_09_26/x_sync 12 l\n2011_09_26/x_sync 12 left\n")
    with pytest.raises(UserError, match=r"s\.txt: line 2: side must be 'l', 'r', '2' or '3'"):
        read_split(p)
    with pytest.raises(UserError, match="split file not found"):
        read_split(tmp_path / "none.txt")
    assert split_path("/d", "eigen", "test").as_posix() == "/d/splits/eigen/test_files.txt"


def test_missing_files_are_counted_and_the_first_named(kitti_root, tmp_path):
    root = tmp_path / "k"
    shutil.copytree(kitti_root, root)
    gone = [root / f"{DRIVE}_extract/image_02/data/0000000002.png", root / f"{DRIVE}_sync/oxts/data/0000000003.txt"]
    for p in gone:
        p.unlink()
    with pytest.raises(UserError) as e:
        open_dataset(root, "eigen", "train", size=(64, 24), raw=True)
    msg = str(e.value)
    # one line: the first missing file, what it is, the split line that names it, and the count of the rest
    assert "\n" not in msg and "1 more file(s) of the split are missing too" in msg
    assert msg.startswith(str(gone[0]) + ": image not found or empty (split line '2011_09_26/")
    with pytest.raises(UserError, match="not a KITTI raw"):
        detect_layout(tmp_path)


def test_corrupt_image_is_a_user_error(woodscape_root, tmp_path):
    root = tmp_path / "w"
    shutil.copytree(woodscape_root, root)
    (root / "rgb_images/00001_FV.png").write_bytes(b"not a png at all")
    ds = open_dataset(root, "eigen", "train", size=(64, 48))
    with pytest.raises(UserError, match=r"00001_FV\.png: cannot decode image"):
        ds[0]


def test_static_frames_are_left_out_of_training(kitti_root, tmp_path):
    root = tmp_path / "k"
    shutil.copytree(kitti_root, root)
    for f in range(4):
        p = root / f"{DRIVE}_sync/oxts/data/{f:010d}.txt"
        vals = p.read_text().split()
        vals[8] = "0.1"  # vf: standing still
        p.write_text(" ".join(vals) + "\n")
    KL._oxts_cached.cache_clear()
    assert len(open_dataset(root, "eigen", "train", size=(64, 24), raw=False)) == 0
    assert len(open_dataset(root, "eigen", "train", size=(64, 24), raw=False, min_speed=0.05)) == 2
    assert len(open_dataset(root, "eigen", "test", size=(64, 24), raw=False)) == 2  # kept outside training


def test_augmentation_jitters_colour_only(kitti_root):
    ds = open_dataset(kitti_root, "eigen", "train", size=(96, 36), raw=True, augment=True)
    torch.manual_seed(0)
    item = ds[1]
    c, a = item["color"], item["color_aug"]
    assert a.shape == c.shape and not torch.equal(a, c)
    assert a.min() >= 0 and a.max() <= 1
    # no flip, no warp: the jittered image stays aligned with the original (edges in the same places)
    gc, ga = c.mean(1), a.mean(1)
    ec, ea = (gc[..., 1:] - gc[..., :-1]).flatten(), (ga[..., 1:] - ga[..., :-1]).flatten()
    assert torch.corrcoef(torch.stack([ec, ea]))[0, 1] > 0.9
    # one draw for the three frames: the same colour transform (frames t-1 and t+1 see the same jitter)
    x = torch.rand(3, 3, 4, 4)
    jittered = 0
    for seed in range(8):
        y = monodepth2_jitter(torch.stack([x[0], x[0], x[0]]), torch.Generator().manual_seed(seed))
        assert torch.allclose(y[0], y[1]) and torch.allclose(y[1], y[2])
        jittered += int(not torch.equal(y[0], x[0]))
    assert 0 < jittered < 8  # p = 0.5: some samples are left as they are


def test_without_odometry_displacements_are_nan(kitti_root, woodscape_root, tmp_path):
    root = tmp_path / "k"
    shutil.copytree(kitti_root, root)
    shutil.rmtree(root / f"{DRIVE}_sync/oxts")
    ds = open_dataset(root, "eigen", "train", size=(64, 24), raw=False)
    assert not ds.has_odometry and len(ds) == 2 and torch.isnan(ds[0]["displacement"]).all()
    ws = tmp_path / "w"
    shutil.copytree(woodscape_root, ws)
    shutil.rmtree(ws / "vehicle_data")
    ds = open_dataset(ws, "eigen", "train", size=(64, 48))
    assert not ds.has_odometry and torch.isnan(ds[0]["displacement"]).all()


def test_car_body_mask_is_read_when_present(woodscape_root, tmp_path):
    root = tmp_path / "w"
    shutil.copytree(woodscape_root, root)
    mask = np.full((242, 320), 255, np.uint8)
    mask[200:] = 0  # the bonnet at the bottom of the image
    (root / "masks").mkdir()
    cv2.imwrite(str(root / "masks/FV.png"), mask)
    item = open_dataset(root, "eigen", "train", size=(160, 121))[0]
    m = item["mask"]
    assert m.shape == (1, 121, 160) and m.dtype == torch.float32
    assert m[0, :95].eq(1).all() and m[0, 105:].eq(0).all()


def test_image_size_must_match_its_calibration(kitti_root, tmp_path):
    root = tmp_path / "k"
    shutil.copytree(kitti_root, root)
    p = root / f"{DRIVE}_sync/image_02/data/0000000001.png"
    cv2.imwrite(str(p), np.zeros((50, 60, 3), np.uint8))
    ds = open_dataset(root, "eigen", "train", size=(64, 24), raw=False)
    with pytest.raises(UserError, match=r"0000000001\.png: image is 60x50 but its calibration is 310x94"):
        ds[0]
