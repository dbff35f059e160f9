"""The frames layout (issue 28): your own recording, a folder of images or one video, with one
calibration file: what it reads (times, speed, splits), how bad input is refused (one line, exit 2,
nothing written), and ``urdn synth --layout frames`` -> ``urdn train`` -> ``urdn eval`` end to end."""

from __future__ import annotations

import json
import shutil

import cv2
import numpy as np
import pytest

from tests.hostile.harness import Untouched, invoke, one_error_line
from urdn_cli.calib import write_camera
from urdn_cli.cameras import Camera
from urdn_cli.data import SplitLine, detect_layout, frame_paths, open_dataset
from urdn_cli.data.layouts import frames as F
from urdn_cli.errors import UserError

W, H = 48, 24


def _camera(w: int = W, h: int = H) -> Camera:
    return Camera("rectilinear", dict(fx=0.8 * w, fy=0.8 * w, cx=w / 2 - 0.5, cy=h / 2 - 0.5), w, h, name="phone")


def _folder(root, n: int = 6, size=(W, H), names=None, calib_size=None, times=None, speed=None):
    """A frames folder: ``n`` PNGs in images/ (``names`` their stems), a calibration, times.txt and
    speed.csv rows when given."""
    (root / "images").mkdir(parents=True)
    rng = np.random.default_rng(0)
    for i in range(n):
        name = names[i] if names else f"{i:04d}"
        w, h = size(i) if callable(size) else size
        cv2.imwrite(str(root / "images" / f"{name}.png"), rng.integers(0, 255, (h, w, 3), dtype=np.uint8))
    write_camera(_camera(*(calib_size or (size(0) if callable(size) else size))), root / "calib.yaml")
    if times is not None:
        (root / "times.txt").write_text("".join(f"{t}\n" for t in times))
    if speed is not None:
        (root / "speed.csv").write_text("timestamp,speed\n" + "".join(f"{t},{v}\n" for t, v in speed))
    return root


def test_found_by_content_times_speed_and_displacements(tmp_path):
    """A folder of images is the frames layout; 2 m/s at 10 Hz is 0.2 m between frames; without split
    files every frame with both neighbours is in each split (fewer than 30)."""
    times = [0.1 * i for i in range(6)]
    root = _folder(tmp_path / "rec", times=times, speed=[(-0.05, 2.0), (0.25, 2.0), (0.6, 2.0)])
    assert detect_layout(root) == "frames"
    ds = open_dataset(root, size=(W, H))
    assert ds.layout == "frames" and ds.has_odometry and len(ds) == 4
    assert [s.line.frame for s in ds.samples] == [1, 2, 3, 4]
    np.testing.assert_allclose(ds.samples[0].displacement, [0.2, 0.2], rtol=1e-5)
    assert ds.samples[0].images == tuple(root / "images" / f"{i:04d}.png" for i in (0, 1, 2))
    assert ds[0]["color"].shape == (3, 3, H, W)
    fp = frame_paths(root, SplitLine("frames", 2, "l"))
    assert fp.image == root / "images" / "0002.png" and fp.calib_dir == root / "calib.yaml"
    # speed rising linearly 0 -> 3 m/s over 0..0.3 s: the trapezoid over frame 1 -> 2 is exact
    shutil.rmtree(root)
    root = _folder(tmp_path / "rec", times=times, speed=[(0.0, 0.0), (0.3, 3.0), (0.6, 3.0)])
    ds = open_dataset(root, size=(W, H))
    np.testing.assert_allclose(ds.samples[0].displacement, [0.5 * (0 + 1) * 0.1, 0.5 * (1 + 2) * 0.1], rtol=1e-5)
    # speed.csv edited in place (no folder's mtime changes): read again, not the cached recording's
    (root / "speed.csv").write_text("timestamp,speed\n0,4\n0.6,4\n")
    np.testing.assert_allclose(open_dataset(root, size=(W, H)).samples[0].displacement, [0.4, 0.4], rtol=1e-5)


def test_without_speed_the_recording_is_scale_ambiguous(tmp_path):
    root = _folder(tmp_path / "rec")
    ds = open_dataset(root, size=(W, H))
    assert not ds.has_odometry and np.isnan(ds.samples[0].displacement).all()
    assert F.recording(root).times is None  # frame numbers, not times: none needed without speed


def test_times_from_file_names_and_the_default_split(tmp_path):
    """Stems of 10 digits and a fraction are seconds, 19-digit integers nanoseconds; 40 frames hold out
    the last 10 % of the centres for test and the 10 % before for val."""
    assert F.name_times([F.Path("1617181920.250.png"), F.Path("1617181920.350.png")]).tolist() == [
        1617181920.25, 1617181920.35]
    ns = F.name_times([F.Path("1617181920250000000.jpg")])
    assert ns.tolist() == [pytest.approx(1617181920.25)]
    assert F.name_times([F.Path("0001.png"), F.Path("0002.png")]) is None  # frame counters
    assert F.split_indices(40, "test") == list(range(35, 39)) and F.split_indices(40, "val") == list(range(31, 35))
    assert F.split_indices(40, "train") == list(range(1, 31))
    # numeric names sort by value (9 before 10), and their times give the speed's clock
    names = [f"{1600000000 + 0.1 * i:.1f}" for i in range(12)]
    root = _folder(tmp_path / "rec", n=12, names=names, speed=[(1599999999.0, 5.0), (1600000002.0, 5.0)])
    rec = F.recording(root)
    assert rec.times_from == "file names" and np.allclose(np.diff(rec.times), 0.1)
    np.testing.assert_allclose(rec.displacements(5)[0], [0.5, 0.5], rtol=1e-5)


def test_speed_from_a_woodscape_vehicle_data_folder(tmp_path):
    root = _folder(tmp_path / "rec", times=[10.0 + 0.1 * i for i in range(6)])
    (root / "vehicle_data" / "rgb_images").mkdir(parents=True)
    for k, t in enumerate((9.9, 10.3, 10.7)):
        (root / "vehicle_data" / "rgb_images" / f"{k:05d}_FV.json").write_text(
            json.dumps({"timestamp": int(t * 1e6), "ego_speed": 36.0}))
    rec = F.recording(root)
    assert rec.speed_from == "vehicle_data"
    np.testing.assert_allclose(rec.displacements(1)[0], [1.0, 1.0], rtol=1e-5)  # 10 m/s × 0.1 s


def _video(path, n: int, size=(W, H)) -> None:
    vw = cv2.VideoWriter(str(path), cv2.VideoWriter_fourcc(*"mp4v"), 5.0, size)
    for i in range(n):
        vw.write(np.full((size[1], size[0], 3), 20 * i, np.uint8))
    vw.release()


def test_a_video_is_decoded_once_and_timed_by_its_frame_rate(tmp_path):
    root = tmp_path / "rec"
    root.mkdir()
    _video(root / "drive.mp4", 7)
    write_camera(_camera(), root / "calib.yaml")
    rec = F.recording(root)
    assert len(rec.frames) == 7 and rec.size == (W, H) and rec.times_from == "frame rate"
    np.testing.assert_allclose(rec.times, np.arange(7) / 5.0)
    img = cv2.imread(str(rec.frames[3]))
    assert abs(float(img.mean()) - 60.0) < 6  # frame 3 is grey 60 (mp4v and JPEG are lossy)
    first = rec.frames[0].stat().st_mtime_ns
    assert F.decoded_frames(root / "drive.mp4") == list(rec.frames)  # reused, not decoded again
    assert rec.frames[0].stat().st_mtime_ns == first


def _bad(tmp_path, root, *needles):
    """``urdn train`` on ``root``: one error line naming the needles, exit 2, nothing written anywhere."""
    with Untouched(tmp_path) as u:
        r = invoke("train", "--preset", "tiny", "--data", root, "--run-dir", tmp_path / "run")
    one_error_line(r, *needles)
    u.assert_unchanged()


def test_bad_input_is_one_line_and_nothing_written(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    # a video that cannot be decoded
    v = tmp_path / "video"
    v.mkdir()
    (v / "drive.mp4").write_bytes(b"\x00\x00\x00\x18ftypmp42" + b"not a video" * 50)
    write_camera(_camera(), v / "calib.yaml")
    _bad(tmp_path, v, "drive.mp4", "cannot decode video")
    # a video cut in half: its first frames decode, the container lists more
    t = tmp_path / "truncated"
    t.mkdir()
    vw = cv2.VideoWriter(str(t / "drive.avi"), cv2.VideoWriter_fourcc(*"MJPG"), 5.0, (W, H))
    for i in range(40):
        vw.write(np.full((H, W, 3), 5 * i, np.uint8))
    vw.release()
    (t / "drive.avi").write_bytes((t / "drive.avi").read_bytes()[:(t / "drive.avi").stat().st_size // 2])
    write_camera(_camera(), t / "calib.yaml")
    _bad(tmp_path, t, "drive.avi", "of the 40 frames it lists (truncated?)")
    # a frames folder with mixed sizes
    _bad(tmp_path, _folder(tmp_path / "mixed", size=lambda i: (W, H) if i != 3 else (W + 2, H)),
         "0003.png", f"{W + 2}x{H}", f"{W}x{H}")
    # a speed file with a gap, and with a negative value
    times = [0.1 * i for i in range(6)]
    gap = [(0.0, 1.0), (0.1, 1.0), (0.2, 1.0), (0.3, 1.0), (2.5, 1.0)]
    _bad(tmp_path, _folder(tmp_path / "gap", times=times, speed=gap), "speed.csv", "line 6", "gap of 2.2 s")
    _bad(tmp_path, _folder(tmp_path / "neg", times=times, speed=[(0.0, 1.0), (0.3, -1.5), (0.6, 1.0)]),
         "speed.csv", "line 3", "negative speed -1.5")
    # a calibration of another size
    _bad(tmp_path, _folder(tmp_path / "size", calib_size=(2 * W, 2 * H)), "calib.yaml",
         f"calibration is {2 * W}x{2 * H} but the frames are {W}x{H}")
    # speed without frame times, frame times of the wrong count
    _bad(tmp_path, _folder(tmp_path / "untimed", speed=[(0.0, 1.0), (1.0, 1.0)]), "needs the frames' times")
    _bad(tmp_path, _folder(tmp_path / "count", times=[0.0, 0.1]), "times.txt", "holds 2 times", "6 frames")


def test_two_calibrations_or_two_videos_are_refused(tmp_path):
    root = _folder(tmp_path / "rec")
    write_camera(_camera(), root / "other.yaml")
    with pytest.raises(UserError, match="2 calibration candidates"):
        F.recording(root)
    (root / "other.yaml").unlink()
    for name in ("a.mp4", "b.mov"):
        _video(root / name, 3)
    with pytest.raises(UserError, match="2 videos"):
        F.recording(root)


# ---------------------------------------------------------------- end to end
TRAIN = ["--preset", "tiny", "--set", "data.size=96x32", "--set", "optim.batch_size=2", "--set",
         "optim.max_steps=2", "--set", "data.workers=0", "--quiet", "--json"]


@pytest.mark.slow  # two 2-step runs and three evaluations: a minute or two on the busy 2-core machine
def test_synth_train_and_evaluate(tmp_path, monkeypatch):
    """``urdn synth --layout frames`` as images (with its speed.csv) and as a video (its speed.csv
    removed): each trains two steps; the scale-aware one is evaluated as it is, the scale-ambiguous
    one is offered median scaling and evaluated with it."""
    monkeypatch.chdir(tmp_path)
    for kind, extra in (("images", []), ("video", ["--video"])):
        r = invoke("synth", tmp_path / kind, "--layout", "frames", "--size", "96x32", "--frames", "10",
                   "--sequences", "1", *extra, "--json")
        assert r.exit_code == 0, r.stderr
    assert sorted(p.name for p in (tmp_path / "images").iterdir()) == [
        "calibration.yaml", "ground_truth", "images", "speed.csv", "times.txt"]
    assert sorted(p.name for p in (tmp_path / "video").iterdir()) == [
        "calibration.yaml", "frames.mp4", "ground_truth", "speed.csv", "times.txt"]
    (tmp_path / "video" / "speed.csv").unlink()
    for kind, speed in (("images", True), ("video", False)):
        data, run = tmp_path / kind, tmp_path / f"run_{kind}"
        r = invoke("train", "--data", data, "--run-dir", run, *TRAIN)
        assert r.exit_code == 0, r.stderr
        s = json.loads(r.stdout)
        assert s["steps"] == 2 and s["scale_ambiguous"] is (not speed)
        args = ["eval", "--data", data, "--checkpoint", run / "checkpoints" / "last.pt", "--gt", "dense", "--json"]
        if not speed:
            r = invoke(*args)
            assert r.exit_code == 0, r.stderr
            rep = json.loads(r.stdout)
            assert rep["scale_aware"] is False and rep["median_scaling"] is False
            assert any("--median-scaling" in w for w in rep["warnings"])  # offered
            args.append("--median-scaling")
        r = invoke(*args)
        assert r.exit_code == 0, r.stderr
        rep = json.loads(r.stdout)
        assert rep["layout"] == "frames" and rep["n_images"] == 8 and rep["scale_aware"] is speed
        assert rep["median_scaling"] is (not speed) and not any("--median-scaling" in w for w in rep["warnings"])
        assert 0 < rep["metrics"]["abs_rel"] < 1.0
        if not speed:
            assert rep["median_ratio"]["median"] > 0
