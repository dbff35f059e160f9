"""Special files (issue 25, part C1): a FIFO, a character device (``/dev/zero``) or a folder where a
regular file is expected is refused with one line, never opened for reading: before the fix a FIFO as a
calibration, a velodyne scan or a split blocked for ever, and ``urdn calib show /dev/zero`` read until
MemoryError. Every reader goes through ``urdn_cli.inputs`` (``regular_file``, ``read_bytes``,
``read_text``).

All cases run in ONE child under an address-space cap with a timeout (``batch.run``): a reader that
opens a FIFO blocks, the child times out and the module fails instead of hanging; ``/dev/zero`` read
whole dies of MemoryError inside the cap. Each case asserts exit 2 and one stderr line naming the file
and its kind; the last test asserts that nothing changed and nothing new is on disk.
"""

from __future__ import annotations

import os
from types import SimpleNamespace

import cv2
import numpy as np
import pytest

from . import batch
from .harness import Untouched, one_error_line

ZERO = "/dev/zero"
FIFO = "a FIFO (named pipe)"
DEVICE = "a character device"


@pytest.fixture(scope="module")
def probe(tmp_path_factory):
    root = tmp_path_factory.mktemp("special")
    d = root / "in"
    d.mkdir()
    names = ("calib.yaml", "scan.bin", "model.pt", "frame.png", "depth.npy", "pred.npy", "eigen.txt",
             "timestamps.txt", "oxts.txt", "vehicle.json", "config.toml", "points.csv", "weights.pth", "gt.png",
             "times.txt", "speed.csv", "video.mp4", "poses.txt", "calib.txt", "odometry_times.txt")
    for n in names:
        os.mkfifo(d / n)
    (d / "folder.yaml").mkdir()
    cv2.imwrite(str(d / "small.png"), np.full((32, 64, 3), 120, np.uint8))
    f = {n: str(d / n) for n in names}
    (d / "ds").mkdir()
    os.mkfifo(d / "ds" / "urdn-synth.json")
    f["urdn-synth.json"] = str(d / "ds" / "urdn-synth.json")
    call = {
        "velodyne": ("urdn_cli.data.kitti:read_velodyne", [f["scan.bin"]]),
        "image": ("urdn_cli.data.dataset:load_image", [f["frame.png"], [64, 32], None]),
        "dense-gt": ("urdn_cli.evaluate.groundtruth:read_depth_npy", [f["depth.npy"]]),
        "depth-png": ("urdn_cli.evaluate.groundtruth:read_depth_png", [f["gt.png"]]),
        "predictions": ("urdn_cli.evaluate.sources:load_predictions", [f["pred.npy"], 2, None, ["a", "b"]]),
        "split": ("urdn_cli.data.splits:read_split", [f["eigen.txt"]]),
        "timestamps": ("urdn_cli.data.kitti_files:read_timestamps", [f["timestamps.txt"]]),
        "oxts": ("urdn_cli.data.kitti_files:read_oxts", [f["oxts.txt"]]),
        "vehicle": ("urdn_cli.data.woodscape:read_vehicle", [f["vehicle.json"]]),
        "config": ("urdn_cli.train.config:load_file", [f["config.toml"]]),
        "points": ("urdn_cli.calib.fit:read_points", [f["points.csv"]]),
        "pretrained": ("urdn_cli.nets.encoder:read_state_dict", [f["weights.pth"]]),
        "times": ("urdn_cli.data.layouts.frames:read_times", [f["times.txt"], 3]),
        "speed": ("urdn_cli.data.layouts.frames:read_speed_csv", [f["speed.csv"]]),
        "video": ("urdn_cli.data.layouts.frames:decoded_frames", [f["video.mp4"], str(d / "cache")]),
        "trajectory": ("urdn_cli.data.trajectory_files:read_trajectory", [f["poses.txt"]]),
        "odometry-calib": ("urdn_cli.data.layouts.kitti_odometry:read_calib", [f["calib.txt"]]),
        "odometry-times": ("urdn_cli.data.layouts.kitti_odometry:read_times", [f["odometry_times.txt"]]),
        "manifest": ("urdn_cli.data.synthetic.manifest:read", [str(d / "ds")]),
        "velodyne-zero": ("urdn_cli.data.kitti:read_velodyne", [ZERO]),
        "checkpoint-zero": ("urdn_cli.nets.checkpoint:load_checkpoint", [ZERO]),
    }
    cases = {k: ("call", fn, args) for k, (fn, args) in call.items()}
    cases.update({
        "calib-fifo": ("cli", ["calib", "show", f["calib.yaml"]]),
        "calib-zero": ("cli", ["calib", "show", ZERO]),
        "calib-folder": ("cli", ["calib", "show", str(d / "folder.yaml")]),
        "predict-checkpoint-fifo": ("cli", ["predict", "--checkpoint", f["model.pt"], str(d / "small.png"),
                                            "--out", str(d / "out")]),
        "predict-image-fifo": ("cli", ["predict", "--checkpoint", f["model.pt"], f["frame.png"],
                                       "--out", str(d / "out")]),
    })
    with Untouched(d) as u:
        results = batch.run(cases, cwd=str(root), gib=2.0, timeout=240)
    return SimpleNamespace(results=results, untouched=u, files=f, d=d, cases=cases)


WHAT = {"velodyne": ("scan.bin", FIFO, "not a velodyne scan"), "image": ("frame.png", FIFO, "not an image"),
        "dense-gt": ("depth.npy", FIFO, "dense ground truth"), "depth-png": ("gt.png", FIFO, "depth PNG"),
        "predictions": ("pred.npy", FIFO, "predictions file"), "split": ("eigen.txt", FIFO, "split file"),
        "timestamps": ("timestamps.txt", FIFO, "timestamps file"), "oxts": ("oxts.txt", FIFO, "OXTS record"),
        "vehicle": ("vehicle.json", FIFO, "vehicle data file"), "config": ("config.toml", FIFO, "config file"),
        "points": ("points.csv", FIFO, "points file"), "pretrained": ("weights.pth", FIFO, "pretrained weights"),
        "times": ("times.txt", FIFO, "frame times file"), "speed": ("speed.csv", FIFO, "speed file"),
        "video": ("video.mp4", FIFO, "not a video file"),
        "trajectory": ("poses.txt", FIFO, "trajectory file"), "odometry-calib": ("calib.txt", FIFO, "calibration"),
        "odometry-times": ("odometry_times.txt", FIFO, "timestamps file"),
        "manifest": ("urdn-synth.json", FIFO, "dataset manifest"),
        "calib-fifo": ("calib.yaml", FIFO, "not a calibration file"),
        "predict-checkpoint-fifo": ("model.pt", FIFO, "not a checkpoint"),
        "predict-image-fifo": ("frame.png", FIFO, "not an image file")}


@pytest.mark.slow  # one child under an address-space cap running every case: ~15-30 s
@pytest.mark.parametrize("case", sorted(WHAT))
def test_fifo_is_refused_without_blocking(probe, case):
    name, kind, what = WHAT[case]
    one_error_line(probe.results[case], probe.files[name], f"is {kind}", what)


@pytest.mark.slow
@pytest.mark.parametrize("case, what", [("calib-zero", "not a calibration file"),
                                        ("velodyne-zero", "not a velodyne scan"),
                                        ("checkpoint-zero", "not a checkpoint")])
def test_character_device_is_refused_unread(probe, case, what):
    one_error_line(probe.results[case], f"{ZERO}: is {DEVICE}", what)


@pytest.mark.slow
def test_folder_as_calibration_is_refused(probe):
    one_error_line(probe.results["calib-folder"], str(probe.d / "folder.yaml"), "is a folder, not a calibration file")


@pytest.mark.slow
def test_nothing_changed_and_nothing_new(probe):
    assert set(probe.results) == set(probe.cases)
    probe.untouched.assert_unchanged()
    assert not (probe.d / "out").exists() and not (probe.d / "cache").exists()
