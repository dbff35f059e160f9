"""The KITTI odometry layout's readers (``data/layouts/kitti_odometry.py``) on files written as the benchmark
writes them, and their refusals: one UserError naming the file."""

from __future__ import annotations

import numpy as np
import pytest

from urdn_cli.data.layouts import detect
from urdn_cli.data.layouts import kitti_odometry as KO
from urdn_cli.data.splits import parse_line
from urdn_cli.errors import UserError

#: a calib.txt as data_odometry_calib ships it (P0..P3, Tr; 12 numbers each): the values published for
#: sequence 00, transcribed (the file is not among ../shared/reference's)
CALIB_00 = """P0: 7.188560000000e+02 0.000000000000e+00 6.071928000000e+02 0.000000000000e+00 0.000000000000e+00 7.188560000000e+02 1.852157000000e+02 0.000000000000e+00 0.000000000000e+00 0.000000000000e+00 1.000000000000e+00 0.000000000000e+00
P1: 7.188560000000e+02 0.000000000000e+00 6.071928000000e+02 -3.861448000000e+02 0.000000000000e+00 7.188560000000e+02 1.852157000000e+02 0.000000000000e+00 0.000000000000e+00 0.000000000000e+00 1.000000000000e+00 0.000000000000e+00
P2: 7.188560000000e+02 0.000000000000e+00 6.071928000000e+02 4.538225000000e+01 0.000000000000e+00 7.188560000000e+02 1.852157000000e+02 -1.130887000000e-01 0.000000000000e+00 0.000000000000e+00 1.000000000000e+00 3.779761000000e-03
P3: 7.188560000000e+02 0.000000000000e+00 6.071928000000e+02 -3.372877000000e+02 0.000000000000e+00 7.188560000000e+02 1.852157000000e+02 2.369057000000e+00 0.000000000000e+00 0.000000000000e+00 1.000000000000e+00 4.915215000000e-03
Tr: 4.276802385584e-04 -9.999672484946e-01 -8.084491683471e-03 -1.198459927713e-02 -7.210626507497e-03 8.081198471645e-03 -9.999413164504e-01 -5.403984729748e-02 9.999738645903e-01 4.859485810390e-04 -7.206933692422e-03 -2.921968648686e-01
"""  # noqa: E501


@pytest.fixture
def seq(tmp_path):
    import cv2

    d = tmp_path / "sequences" / "00"
    (d / "image_2").mkdir(parents=True)
    (d / "calib.txt").write_text(CALIB_00)
    (d / "times.txt").write_text("0.000000e+00\n1.036630e-01\n2.073261e-01\n")
    for i in range(3):
        cv2.imwrite(str(d / "image_2" / f"{i:06d}.png"), np.full((37, 124, 3), 40 * i, np.uint8))
    (tmp_path / "poses").mkdir()
    P = np.stack([np.eye(4)] * 3)
    P[:, 2, 3] = [0.0, 0.8, 1.7]
    (tmp_path / "poses" / "00.txt").write_text("".join(" ".join(f"{v:e}" for v in p[:3].ravel()) + "\n" for p in P))
    return tmp_path


def test_the_benchmarks_files_read(seq):
    assert detect(seq) == "odometry"
    cal = KO.read_calib(seq / "sequences" / "00" / "calib.txt")
    assert set(cal) == {"P0", "P1", "P2", "P3", "Tr"} and cal["P2"][0, 3] == 45.38225
    # camera 2 from camera 0: K^-1 P2[:, 3] = (45.38225 - 607.1928 * 0.003779761) / 718.856 m to the right, ...
    t = KO.T_cam_from_cam0(cal["P2"])[:3, 3]
    z = 3.779761e-03
    assert t[2] == pytest.approx(z)
    assert t[0] == pytest.approx((45.38225 - 607.1928 * z) / 718.856, rel=1e-12)
    assert t[1] == pytest.approx((-1.130887e-01 - 185.2157 * z) / 718.856, rel=1e-12)
    cam = KO.camera(seq, 0, "2")
    assert (cam.model, cam.width, cam.height) == ("rectilinear", 124, 37)
    assert (cam.params["fx"], cam.params["cx"], cam.params["cy"]) == (718.856, 607.1928, 185.2157)
    np.testing.assert_allclose(KO.read_times(seq / "sequences" / "00" / "times.txt"), [0, 0.103663, 0.2073261])
    assert KO.read_poses(seq / "poses" / "00.txt")[2, 2, 3] == 1.7
    assert KO.sequence_frames(seq, 0) == 3
    assert KO.sequence_folder(seq / "sequences" / "00" / "image_2") == (seq, 0, "2")
    assert KO.sequence_folder(seq / "poses") is None


def test_monodepth2_lines_and_samples(seq):
    ln = parse_line("0 1 l")
    fp = KO.frame_paths(seq, ln)
    assert fp.image.name == "000001.png" and fp.camera_id == "02" and fp.calib_dir.name == "calib.txt"
    assert KO.calibration_key(ln, fp) == "00/image_2"
    samples, cams, odo = KO.samples(seq, [ln], raw=False, train=True, min_speed=0.5)
    assert odo and list(cams) == ["00/2/rect"]
    np.testing.assert_allclose(samples[0].displacement, [0.8, 0.9], rtol=1e-6)
    # 1.7 m in 0.2073 s is 8.2 m/s: a min_speed above it leaves the line out
    assert KO.samples(seq, [ln], raw=False, train=True, min_speed=9.0)[0] == []
    with pytest.raises(UserError, match=r"image not found or empty \(split line '0 3 l'\)"):
        KO.samples(seq, [parse_line("0 3 l")], raw=False, train=True, min_speed=0.0)
    with pytest.raises(UserError, match="start with a sequence number"):
        KO.frame_paths(seq, parse_line("2011_09_26/x_sync 1 l"))


@pytest.mark.parametrize("text, problem", [
    (CALIB_00.replace("P2:", "Q2:"), "no P2"),
    (CALIB_00.replace(" 3.779761000000e-03", ""), "P2: expected 12 finite numbers, got 11"),
    (CALIB_00.replace("4.538225000000e+01", "nan"), "P2: expected 12 finite numbers"),
    (CALIB_00.replace("4.538225000000e+01", "x"), "P2: not numbers"),
])
def test_bad_calibrations_are_one_line(tmp_path, text, problem):
    p = tmp_path / "calib.txt"
    p.write_text(text)
    with pytest.raises(UserError, match=problem) as e:
        KO.read_calib(p)
    assert str(p) in str(e.value)


def test_bad_times_and_poses_are_one_line(tmp_path):
    t = tmp_path / "times.txt"
    t.write_text("0.0\nabc\n")
    with pytest.raises(UserError, match="line 2: not a number of seconds"):
        KO.read_times(t)
    tum = tmp_path / "00.txt"
    tum.write_text("0 0 0 0 0 0 0 1\n")
    with pytest.raises(UserError, match="got a TUM trajectory"):
        KO.read_poses(tum)
    with pytest.raises(UserError, match="ground-truth poses not found"):
        KO.read_poses(tmp_path / "11.txt")
    with pytest.raises(UserError, match="calibration not found"):
        KO.read_calib(tmp_path / "nope.txt")


def test_writer_writes_what_the_readers_read(tmp_path):
    w = KO.Writer(tmp_path)
    P = {k: np.hstack([np.diag([100.0, 100.0, 1.0]), np.zeros((3, 1))]) for k in ("P0", "P1", "P2", "P3")}
    P["P2"][0, 3] = 6.0
    w.sequence(3, KO.calib_text(P, np.eye(4)[:3]), [0.0, 0.1])
    for i in range(2):
        w.frame(3, "2", i, np.full((8, 16, 3), 0.5), np.full((8, 16), 7.0, np.float32))
    poses = np.stack([np.eye(4), np.eye(4)])
    poses[1, 2, 3] = 1.25
    w.poses(3, poses)
    w.splits({"train": [KO.split_line(3, 0)]}, {3: [KO.split_line(3, 0)]})
    assert detect(tmp_path) == "odometry"
    np.testing.assert_allclose(KO.read_calib(KO.calib_path(tmp_path, 3))["P2"], P["P2"])
    assert KO.read_poses(KO.poses_path(tmp_path, 3))[1, 2, 3] == 1.25
    assert KO.image_size(KO.image_path(tmp_path, 3, "2", 1)) == (16, 8)
    assert np.load(KO.dense_path(tmp_path, 3, "2", 0)).mean() == 7.0
    assert (tmp_path / "splits" / "odom" / "test_files_03.txt").read_text() == "3 0 l\n"
