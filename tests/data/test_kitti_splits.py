"""Monodepth2's splits as they ship (side letters, odometry and benchmark lines, eigen_full's drive
ends) and KITTI's ``timestamps.txt`` with lost frames (blank lines keep their index)."""

from __future__ import annotations

import shutil
from pathlib import Path

import numpy as np
import pytest

from urdn_cli.data import SplitLine, open_dataset, read_split
from urdn_cli.data import kitti as K
from urdn_cli.data import kitti_files as KF
from urdn_cli.data.layouts import kitti_raw as KL
from urdn_cli.errors import UserError

DATE = "2011_09_26"
DRIVE = f"{DATE}/{DATE}_drive_0001"


def test_side_letters_odometry_and_benchmark_lines(tmp_path):
    p = tmp_path / "s.txt"
    # eigen_benchmark's unpadded frames, Monodepth2's side_map letters 2/3, an odom line (sequence 9)
    p.write_text("2011_09_26/2011_09_26_drive_0002_sync 69 2\n2011_09_26/2011_09_26_drive_0002_sync 54 3\n9 0 l\n")
    lines = read_split(p)
    assert lines == [SplitLine("2011_09_26/2011_09_26_drive_0002_sync", 69, "2"),
                     SplitLine("2011_09_26/2011_09_26_drive_0002_sync", 54, "3"), SplitLine("9", 0, "l")]
    assert [K.camera_id(ln.side) for ln in lines] == ["02", "03", "02"]
    assert K.camera_id("r") == "03"
    with pytest.raises(UserError, match="'l', 'r', '2' or '3'"):
        K.camera_id("4")
    # benchmark/test_files.txt: KITTI's depth-prediction test images, no ground truth anywhere
    p.write_text("image 0\nimage 1\n")
    with pytest.raises(UserError) as e:
        read_split(p)
    msg = str(e.value)
    assert msg.startswith(f"{p}: line 1: 'image 0' names an image of KITTI's depth-prediction test set")
    assert "no public ground truth" in msg and "\n" not in msg


def _stamp(t: float) -> str:
    return KF.format_timestamp(int(round(t * 1e9)))


def test_blank_timestamp_lines_keep_their_index(tmp_path):
    t = 1317046000.0 + 0.1036 * np.arange(6)
    p = tmp_path / "timestamps.txt"
    text = [_stamp(x) for x in t]
    text[2] = ""  # KITTI's lost frame: the line is there, empty
    p.write_text("\n".join(text) + "\n")
    ts = KF.read_timestamps(p)
    assert ts.shape == (6,) and np.isnan(ts[2])
    np.testing.assert_allclose(ts[[0, 1, 3, 4, 5]], t[[0, 1, 3, 4, 5]], atol=1e-6)  # frame 3 is still frame 3
    # a lost frame matches nothing and is never matched
    got = K.match_timestamps(np.array([t[3] + 0.001, t[2], np.nan]), ts)
    np.testing.assert_array_equal(got, [3, -1, -1])
    assert KL.neighbour_problem(ts, 4) is None
    assert KL.neighbour_problem(ts, 3) == "frame 2 has no timestamp (a blank line: its data was lost)"
    assert KL.neighbour_problem(ts, 0) == "no frame before it in the drive (6 frames)"
    assert KL.neighbour_problem(ts, 5) == "no frame after it in the drive (6 frames)"
    p.write_text(_stamp(t[0]) + "\nnot a time\n")
    with pytest.raises(UserError, match="line 2: not a KITTI timestamp"):
        KF.read_timestamps(p)


@pytest.fixture
def kitti(kitti_root, tmp_path):
    root = tmp_path / "k"
    shutil.copytree(kitti_root, root)
    return root


def _write_split(root, name, kind, frames):
    d = root / "splits" / name
    d.mkdir(parents=True, exist_ok=True)
    (d / f"{kind}_files.txt").write_text("".join(f"{DRIVE}_sync {f} l\n" for f in frames))


@pytest.mark.slow  # copies the session's synthetic KITTI tree (~1 s)
def test_eigen_full_drive_ends_are_skipped_and_counted(kitti):
    # the drives have sync frames 0..3: frames 0 and 3 have no neighbour on one side
    _write_split(kitti, "eigen_full", "train", [0, 1, 2, 3])
    for raw in (True, False):
        ds = open_dataset(kitti, "eigen_full", "train", size=(64, 24), raw=raw, min_speed=0.0)
        assert [s.line.frame for s in ds.samples] == [1, 2]
        assert ds.skipped == [(f"{DRIVE}_sync 0000000000 l", "no frame before it in the drive (4 frames)"),
                              (f"{DRIVE}_sync 0000000003 l", "no frame after it in the drive (4 frames)")]
        assert ds.at_size((32, 12)).skipped == ds.skipped


@pytest.mark.slow  # copies the session's synthetic KITTI tree (~1 s)
def test_a_gap_in_timestamps_drops_its_neighbours_only_and_shifts_nothing(kitti):
    stamps = kitti / f"{DRIVE}_sync" / "image_02" / "timestamps.txt"
    lines = stamps.read_text().splitlines()
    before = KL.extract_frame(kitti, f"{DRIVE}_sync", "02", 3)
    lines[1] = ""  # sync frame 1 lost
    stamps.write_text("\n".join(lines) + "\n")
    # frame 3 is still the exposure it was (dropping the line would make it frame 2's)
    assert KL.extract_frame(kitti, f"{DRIVE}_sync", "02", 3) == before
    with pytest.raises(UserError, match="sync frame 1 has no timestamp"):
        KL.extract_frame(kitti, f"{DRIVE}_sync", "02", 1)
    _write_split(kitti, "gap", "train", [1, 2])
    ds = open_dataset(kitti, "gap", "train", size=(64, 24), raw=True, min_speed=0.0)
    assert len(ds) == 0
    assert [why for _, why in ds.skipped] == ["frame 1 has no timestamp (a blank line: its data was lost)"] * 2


@pytest.mark.slow  # copies the session's synthetic KITTI tree (~1 s)
def test_time_between_frames_comes_from_the_image_timestamps(kitti):
    # the OXTS clock is off by 40 ms at frame 2; the images' own stamps give Δt
    oxts = kitti / f"{DRIVE}_sync" / "oxts" / "timestamps.txt"
    ts_oxts = KF.read_timestamps(oxts)
    shifted = ts_oxts.copy()
    shifted[2] += 0.040
    oxts.write_text("".join(_stamp(x) + "\n" for x in shifted))
    KL._oxts_cached.cache_clear()
    img = KF.read_timestamps(kitti / f"{DRIVE}_sync" / "image_02" / "timestamps.txt")
    vf = np.array([KF.read_oxts(kitti / f"{DRIVE}_sync" / "oxts" / "data" / f"{f:010d}.txt")[8] for f in (0, 1, 2)])
    want = [0.5 * (vf[0] + vf[1]) * (img[1] - img[0]), 0.5 * (vf[1] + vf[2]) * (img[2] - img[1])]
    _write_split(kitti, "one", "train", [1])
    for raw in (True, False):
        ds = open_dataset(kitti, "one", "train", size=(64, 24), raw=raw, min_speed=0.0)
        np.testing.assert_allclose(ds.samples[0].displacement, want, rtol=1e-6)
    # the OXTS stream's own Δt would be 40 ms longer on the second step
    d_oxts, _ = K.oxts_displacements(shifted, np.stack([np.r_[np.zeros(8), v, np.zeros(21)] for v in vf]), 1)
    assert d_oxts[1] == pytest.approx(want[1] + 0.5 * (vf[1] + vf[2]) * 0.040, rel=1e-5)


def test_auto_training_split_is_eigen_zhou_where_the_dataset_has_it(tmp_path):
    from urdn_cli.train.config import build
    from urdn_cli.train.training_data import training_split

    cfg = build("tiny", sets=[f'data.root="{tmp_path}"'])
    assert cfg.data.split == "auto"
    assert training_split(cfg) == "eigen"  # urdn synth's one-date KITTI and WoodScape trees
    _write_split(tmp_path, "eigen", "train", [1])
    assert training_split(cfg) == "eigen"
    _write_split(tmp_path, "eigen_zhou", "train", [1])
    assert training_split(cfg) == "eigen_zhou"  # Monodepth2's default training split
    cfg.data.split = "eigen_full"
    assert training_split(cfg) == "eigen_full"  # named: as it is


@pytest.mark.slow  # copies the session's synthetic KITTI tree (~1 s)
def test_rectified_frames_without_camera_timestamps_are_timed_by_oxts(kitti):
    oxts = KF.read_timestamps(kitti / f"{DRIVE}_sync" / "oxts" / "timestamps.txt")
    vf = np.array([KF.read_oxts(kitti / f"{DRIVE}_sync" / "oxts" / "data" / f"{f:010d}.txt")[8] for f in (0, 1, 2)])
    (kitti / f"{DRIVE}_sync" / "image_02" / "timestamps.txt").unlink()
    _write_split(kitti, "one", "train", [1])
    ds = open_dataset(kitti, "one", "train", size=(64, 24), raw=False, min_speed=0.0)
    want = [0.5 * (vf[0] + vf[1]) * (oxts[1] - oxts[0]), 0.5 * (vf[1] + vf[2]) * (oxts[2] - oxts[1])]
    np.testing.assert_allclose(ds.samples[0].displacement, want, rtol=1e-6)
    # raw frames are matched by the camera's timestamps: without them, one line naming the file
    with pytest.raises(UserError, match=r"image_02/timestamps\.txt: timestamps not found or empty"):
        open_dataset(kitti, "one", "train", size=(64, 24), raw=True, min_speed=0.0)


def test_improved_ground_truth_where_data_depth_annotated_unpacks(tmp_path):
    folder = f"{DRIVE}_sync"
    assert KL.improved_groundtruth(tmp_path, folder, "02", 5) is None
    unpacked = KL.groundtruth_path(tmp_path / "val" / f"{DATE}_drive_0001_sync", "02", 5)
    unpacked.parent.mkdir(parents=True)
    unpacked.write_bytes(b"png")
    # data_depth_annotated.zip as unpacked: <root>/val/<drive>_sync/proj_depth/groundtruth/image_02/
    assert unpacked == tmp_path / f"val/{DATE}_drive_0001_sync/proj_depth/groundtruth/image_02/0000000005.png"
    assert KL.improved_groundtruth(tmp_path, folder, "02", 5) == unpacked
    assert KL.improved_groundtruth(tmp_path, folder, "03", 5) is None
    moved = KL.groundtruth_path(tmp_path / folder, "02", 5)  # Monodepth2's: moved into the raw drive
    moved.parent.mkdir(parents=True)
    moved.write_bytes(b"png")
    assert KL.improved_groundtruth(tmp_path, folder, "02", 5) == moved


REFERENCE = Path(__file__).resolve().parents[3] / "shared" / "reference" / "splits"


@pytest.mark.skipif(not REFERENCE.is_dir(), reason="../shared/reference is absent")
def test_monodepth2_split_files_as_they_ship():
    eigen = read_split(REFERENCE / "eigen" / "test_files.txt")
    bench = read_split(REFERENCE / "eigen_benchmark" / "test_files.txt")
    zhou = [ln for kind in ("train", "val") for ln in read_split(REFERENCE / "eigen_zhou" / f"{kind}_files.txt")]
    assert (len(eigen), len(bench), len(zhou)) == (697, 652, 39810 + 4424)
    # eigen_benchmark's unpadded frame numbers name the same sync frames as eigen's padded ones
    assert bench[0] == eigen[0] == SplitLine("2011_09_26/2011_09_26_drive_0002_sync", 69, "l")
    assert set(bench) <= set(eigen) and {ln.side for ln in zhou} == {"l", "r"}
    assert {K.camera_id(ln.side) for ln in zhou} == {"02", "03"}
