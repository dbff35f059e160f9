"""Visual odometry end to end on a ``urdn synth --layout odometry`` dataset: the KITTI odometry layout as
written (and Monodepth2's odom lines) read back, a pose checkpoint run along a sequence by ``urdn predict
--poses`` (KITTI and TUM files) and scored by ``urdn eval --task pose``, against Monodepth2's
``evaluate_pose.py`` (transcribed) fed the same network outputs."""

from __future__ import annotations

import dataclasses
import json
import shutil

import cv2
import numpy as np
import pytest
import torch
from typer.testing import CliRunner

from tests.disk import TEST_WIDTH
from tests.evaluate import monodepth2_pose_reference as M2
from tests.evaluate.checkpoint_fixture import make_checkpoint
from urdn_cli.cli.main import app
from urdn_cli.data import read_split, split_path
from urdn_cli.data import trajectory_files as TF
from urdn_cli.data.dataset import load_image, open_dataset
from urdn_cli.data.layouts import detect
from urdn_cli.data.layouts import kitti_odometry as KO
from urdn_cli.data.splits import parse_line
from urdn_cli.evaluate import odometry as O
from urdn_cli.nets import PoseNet
from urdn_cli.nets.checkpoint import load_checkpoint

pytestmark = pytest.mark.slow  # the module's dataset renders in ~3 s

FRAMES = 7


@pytest.fixture(scope="module")
def odom(tmp_path_factory):
    out = tmp_path_factory.mktemp("odo") / "kitti_odom"
    r = CliRunner().invoke(app, ["synth", str(out), "--layout", "odometry", "--sequences", "3", "--frames",
                                 str(FRAMES), "--size", "160x64", "--json"])
    assert r.exit_code == 0, r.stderr
    return out


@pytest.fixture(scope="module")
def pose_ckpt(odom, tmp_path_factory):
    """A checkpoint with an (untrained, seeded) pose network, trained camera: sequence 02's."""
    path = tmp_path_factory.mktemp("ck") / "last.pt"
    make_checkpoint(path, KO.camera(odom, 2, "2"), size=(64, 32))
    torch.manual_seed(7)
    ck = load_checkpoint(path)
    dataclasses.replace(ck, models={**ck.models, "pose": PoseNet(18, width=TEST_WIDTH).state_dict()}).save(path)
    return path


def run(*args):
    return CliRunner().invoke(app, [str(a) for a in args])


def test_the_layout_as_written(odom):
    assert detect(odom) == "odometry"
    assert sorted(p.name for p in (odom / "sequences").iterdir()) == ["00", "01", "02"]
    gt = KO.read_poses(odom / "poses" / "02.txt")
    assert gt.shape == (FRAMES, 4, 4) and np.array_equal(gt[0], np.eye(4))
    steps = np.linalg.norm(np.diff(gt[:, :3, 3], axis=0), axis=1)
    assert (steps > 0.3).all() and (steps < 3).all()  # a car at 3-30 m/s, 10 Hz
    assert len(KO.read_times(odom / "sequences" / "02" / "times.txt")) == FRAMES
    cal = KO.read_calib(odom / "sequences" / "02" / "calib.txt")
    assert set(cal) == {"P0", "P1", "P2", "P3", "Tr"}
    # KITTI's rectified cameras: one pinhole, camera 2 some 6 cm left of camera 0, camera 1 0.54 m right
    assert KO.T_cam_from_cam0(cal["P2"])[0, 3] == pytest.approx(0.06, abs=0.005)
    assert KO.T_cam_from_cam0(cal["P1"])[0, 3] == pytest.approx(-0.537, abs=0.005)
    cam = KO.camera(odom, 2)
    assert cam.model == "rectilinear" and cam.params["fx"] == cal["P2"][0, 0]
    # Monodepth2's split files: test_files_NN.txt frames 0..N-2 (pairs), train/val with both neighbours
    test = (odom / "splits" / "odom" / "test_files_02.txt").read_text().splitlines()
    assert test == [f"2 {f} l" for f in range(FRAMES - 1)]
    assert [str(x) for x in read_split(split_path(odom, "odom", "train"))][:1] == ["0 0000000001 l"]


def test_monodepth2_odom_lines_read_and_train_samples_carry_the_pose_displacements(odom):
    ln = parse_line("9 0 l")
    assert (KO.sequence_of(ln), KO.camera_of(ln.side), ln.frame) == (9, "2", 0)
    fp = KO.frame_paths(odom, parse_line("2 3 l"))
    assert fp.image == odom / "sequences" / "02" / "image_2" / "000003.png" and fp.image.is_file()
    ds = open_dataset(odom, "odom", "train", size=(64, 32), raw=False)
    assert ds.has_odometry and len(ds) == FRAMES - 2
    gt = KO.read_poses(odom / "poses" / "00.txt")
    s = ds.samples[0]  # "0 1 l": frames 0, 1, 2
    np.testing.assert_allclose(s.displacement, np.linalg.norm(np.diff(gt[0:3, :3, 3], axis=0), axis=1), rtol=1e-5)
    assert ds.cameras["00/2/rect"].width == 64


def test_ground_truth_scored_against_itself_is_zero(odom):
    r = run("eval", "--task", "pose", "--data", odom, "--sequence", "02", "--predictions", odom / "poses" / "02.txt",
            "--json")
    assert r.exit_code == 0, r.stderr
    rep = json.loads(r.stdout)
    assert rep["ate"]["mean"] == pytest.approx(0, abs=1e-6) and rep["ate_metric"]["mean"] == pytest.approx(0, abs=1e-6)
    assert rep["scale"] == pytest.approx(1, abs=1e-5) and rep["snippets"] == FRAMES - 1
    assert rep["kitti"] == {"t_err": None, "r_err": None, "segments": 0} and "no segment of 100 m" in r.stderr


def test_checkpoint_predicted_and_scored_as_monodepth2_scores_it(odom, pose_ckpt, tmp_path):
    out = tmp_path / "traj"
    r = run("predict", "--poses", odom / "sequences" / "02", "--checkpoint", pose_ckpt, "--out", out, "--json")
    assert r.exit_code == 0, r.stderr
    info = json.loads(r.stdout)
    assert info["files"] == [str(out / "02.txt"), str(out / "02.tum.txt")] and info["frames"] == FRAMES
    kitti, _ = TF.read_trajectory(out / "02.txt")
    tum, stamps = TF.read_trajectory(out / "02.tum.txt")
    assert kitti.shape == (FRAMES, 4, 4) and np.array_equal(kitti[0], np.eye(4))
    np.testing.assert_allclose(tum, kitti, atol=1e-5)
    np.testing.assert_allclose(stamps, KO.read_times(odom / "sequences" / "02" / "times.txt"), atol=1e-6)
    # the reference: the network's own outputs on each pair at the training size, carried to camera 0,
    # through Monodepth2's loop
    ck = load_checkpoint(pose_ckpt)
    net = PoseNet(18, width=TEST_WIDTH).eval()
    net.load_state_dict(ck.models["pose"])
    imgs = [torch.from_numpy(load_image(odom / "sequences" / "02" / "image_2" / f"{i:06d}.png", (64, 32)))
            for i in range(FRAMES)]
    with torch.no_grad():
        aa, tr = net(torch.stack([torch.cat([imgs[i], imgs[i + 1]]) for i in range(FRAMES - 1)]))
    # each motion [R | t] with R by OpenCV's Rodrigues: Monodepth2's rot_from_axisangle divides by angle + 1e-7,
    # which at an untrained network's ~1e-3 rad is 1e-4 of the rotation and moves the ATE by ~2e-6
    local2 = []
    for a, t in zip(aa.double().numpy(), tr.double().numpy(), strict=True):
        M = np.eye(4)
        M[:3, :3], M[:3, 3] = cv2.Rodrigues(a)[0], t
        local2.append(M)
    T02 = np.linalg.inv(KO.T_cam_from_cam0(KO.read_calib(odom / "sequences" / "02" / "calib.txt")["P2"]))
    local0 = np.stack([T02 @ T @ np.linalg.inv(T02) for T in local2])
    gt = np.loadtxt(odom / "poses" / "02.txt").reshape(-1, 3, 4)
    ref = np.array(M2.evaluate_pose(gt, local0))
    r = run("eval", "--task", "pose", "--data", odom, "--sequence", "02", "--checkpoint", pose_ckpt, "--json")
    assert r.exit_code == 0, r.stderr
    rep = json.loads(r.stdout)
    assert rep["ate"]["mean"] == pytest.approx(ref.mean(), abs=1e-6)
    assert rep["ate"]["std"] == pytest.approx(ref.std(), abs=1e-6)
    assert rep["checkpoint"] == str(pose_ckpt) and rep["frame"].startswith("camera 0")
    assert rep["ate_metric"]["mean"] >= rep["ate"]["mean"]
    r = run("eval", "--task", "pose", "--data", odom, "--sequence", "02", "--predictions", out / "02.tum.txt",
            "--json")
    assert r.exit_code == 0, r.stderr
    assert json.loads(r.stdout)["ate"]["mean"] == pytest.approx(ref.mean(), abs=1e-4)  # the file's 9 digits


@pytest.mark.parametrize("case", ["model_pt", "count", "no_sequence", "not_digits", "both", "device"])
def test_pose_refusals_are_one_line(odom, pose_ckpt, tmp_path, case):
    light = tmp_path / "model.pt"
    make_checkpoint(light, KO.camera(odom, 2, "2"), size=(64, 32))
    short = tmp_path / "short.txt"
    short.write_text(TF.kitti_poses_text(np.stack([np.eye(4)] * 3)))
    args = {"model_pt": ["--sequence", "02", "--checkpoint", light],
            "count": ["--sequence", "02", "--predictions", short],
            "no_sequence": ["--predictions", short],
            "not_digits": ["--sequence", "nine", "--predictions", short],
            "both": ["--sequence", "02", "--predictions", short, "--checkpoint", pose_ckpt],
            "device": ["--sequence", "02", "--checkpoint", pose_ckpt, "--device", "banana"]}[case]
    before = sorted(p.name for p in tmp_path.iterdir())
    r = run("eval", "--task", "pose", "--data", odom, *args)
    assert r.exit_code == 2 and r.stderr.startswith("error: ") and len(r.stderr.strip().splitlines()) == 1
    assert "Traceback" not in r.stderr
    assert sorted(p.name for p in tmp_path.iterdir()) == before
    if case == "count":
        assert f"3 poses for the {FRAMES} frames" in r.stderr and str(short) in r.stderr


def test_speed_makes_the_trajectory_metric(odom, pose_ckpt, tmp_path):
    seq = odom / "sequences" / "02"
    times = KO.read_times(seq / "times.txt")
    gt = KO.read_poses(odom / "poses" / "02.txt")[:FRAMES] if hasattr(KO, "read_poses") else \
        TF.read_trajectory(odom / "poses" / "02.txt")[0][:FRAMES]
    steps = np.linalg.norm(np.diff(gt[:, :3, 3], axis=0), axis=1)
    # a speed on the frames' clock whose trapezoid steps are the true ones: v_0 = v_1, then v_{i+1} = 2·s/Δt − v_i
    v = [steps[0] / (times[1] - times[0])]
    for i, s in enumerate(steps):
        v.append(2 * s / (times[i + 1] - times[i]) - v[-1])
    speed = tmp_path / "speed.csv"
    speed.write_text("timestamp,speed\n" + "".join(f"{t:.9f},{x:.9f}\n" for t, x in zip(times, v, strict=False)))
    out = tmp_path / "m"
    r = run("predict", "--poses", seq, "--checkpoint", pose_ckpt, "--out", out, "--speed", speed, "--json")
    assert r.exit_code == 0, r.stderr
    assert json.loads(r.stdout)["metric"] and "--speed" not in r.stderr
    traj, _ = TF.read_trajectory(out / "02.txt")
    # camera 2's step lengths are the odometry's; camera 0 (the poses' frame) is 6 cm beside it, so its steps
    # differ only by the baseline's turn
    np.testing.assert_allclose(np.linalg.norm(np.diff(traj[:, :3, 3], axis=0), axis=1), steps, rtol=0.05)
    plain = tmp_path / "p"
    r0 = run("predict", "--poses", seq, "--checkpoint", pose_ckpt, "--out", plain)
    assert r0.exit_code == 0 and "give --speed for a metric trajectory" in r0.stderr
    own, _ = TF.read_trajectory(plain / "02.txt")
    # without a speed the (untrained) network's own lengths: millimetres where the drive went metres
    assert np.linalg.norm(np.diff(own[:, :3, 3], axis=0), axis=1).sum() < 0.05 * steps.sum()
    # a speed that does not span the frames: one line, nothing written
    short = tmp_path / "short.csv"
    short.write_text(f"{times[2]},5\n{times[-1]},5\n")
    bad = run("predict", "--poses", seq, "--checkpoint", pose_ckpt, "--out", tmp_path / "x", "--speed", short)
    assert bad.exit_code == 2 and "does not cover the frames" in bad.stderr and not (tmp_path / "x").exists()


def test_predict_poses_refuses_model_pt_and_writes_nothing(odom, tmp_path):
    light = tmp_path / "model.pt"
    make_checkpoint(light, KO.camera(odom, 2, "2"), size=(64, 32))
    r = run("predict", "--poses", odom / "sequences" / "02", "--checkpoint", light, "--out", tmp_path / "t")
    assert r.exit_code == 2 and "no pose network" in r.stderr and len(r.stderr.strip().splitlines()) == 1
    assert not (tmp_path / "t").exists()


def test_trained_on_the_odom_split_then_predicted_and_scored(odom, tmp_path, monkeypatch):
    """Two training steps on Monodepth2's odom split of the synthetic layout (rectified frames, displacements
    from the poses), then the run's last.pt along test sequence 02, scored: the whole chain runs."""
    monkeypatch.chdir(tmp_path)
    r = run("train", "--preset", "tiny", "--data", odom, "--run-dir", tmp_path / "run", "--quiet", "--json",
            "--set", "data.split=odom", "--set", "data.raw=false", "--set", "data.size=64x32",
            "--set", "optim.max_steps=2", "--set", "optim.batch_size=2", "--set", "run.validate=false")
    assert r.exit_code == 0, r.stderr
    summary = json.loads(r.stdout)
    assert summary["steps"] == 2 and summary["scale_ambiguous"] is False  # the poses gave displacements
    last = tmp_path / "run" / "checkpoints" / "last.pt"
    r = run("predict", "--poses", odom / "sequences" / "02" / "image_2", "--checkpoint", last, "--out",
            tmp_path / "traj", "--format", "kitti")
    assert r.exit_code == 0, r.stderr
    assert sorted(p.name for p in (tmp_path / "traj").iterdir()) == ["02.txt"]
    r = run("eval", "--task", "pose", "--data", odom, "--sequence", "2", "--predictions", tmp_path / "traj" / "02.txt",
            "--report", tmp_path / "pose.json")
    assert r.exit_code == 0, r.stderr
    rep = json.loads((tmp_path / "pose.json").read_text())
    assert rep["frames"] == FRAMES and rep["snippets"] == FRAMES - 1
    assert np.isfinite(rep["ate"]["mean"]) and rep["ate"]["mean"] <= rep["ate_metric"]["mean"]
    assert "ATE" in r.stdout and "(metric)" in r.stdout


def test_depth_eval_on_the_odometry_layout_points_to_task_pose(odom, tmp_path):
    np.save(tmp_path / "p.npy", np.ones((FRAMES - 1, 47, 143), np.float32))
    r = run("eval", "--data", odom, "--split", "odom", "--predictions", tmp_path / "p.npy", "--gt", "dense")
    assert r.exit_code == 2 and "--task pose" in r.stderr and len(r.stderr.strip().splitlines()) == 1


def test_predict_poses_never_writes_over_the_ground_truth(odom, pose_ckpt, tmp_path):
    gt = odom / "poses" / "02.txt"
    before = gt.read_bytes()
    r = run("predict", "--poses", odom / "sequences" / "02", "--checkpoint", pose_ckpt, "--out", odom / "poses")
    assert r.exit_code == 2 and str(gt) in r.stderr and len(r.stderr.strip().splitlines()) == 1
    assert gt.read_bytes() == before and not (odom / "poses" / "02.tum.txt").exists()
    (tmp_path / "p.txt").write_bytes(before)
    r = run("eval", "--task", "pose", "--data", odom, "--sequence", "02", "--predictions", tmp_path / "p.txt",
            "--report", gt)
    assert r.exit_code == 2 and "ground-truth poses" in r.stderr and len(r.stderr.strip().splitlines()) == 1
    assert gt.read_bytes() == before


def test_a_plain_folder_of_frames_gives_the_cameras_own_poses(odom, pose_ckpt, tmp_path):
    """The same frames copied to a folder without calib.txt: poses of camera 2 itself, timestamps the frame
    indices; carried to camera 0 they are the sequence's trajectory."""
    frames = tmp_path / "frames"
    shutil.copytree(odom / "sequences" / "02" / "image_2", frames)
    r = run("predict", "--poses", frames, "--checkpoint", pose_ckpt, "--out", tmp_path / "a", "--json")
    assert r.exit_code == 0, r.stderr
    assert json.loads(r.stdout)["frame"] == "the images' camera"
    own, stamps = TF.read_trajectory(tmp_path / "a" / "frames.tum.txt")
    np.testing.assert_array_equal(stamps, np.arange(FRAMES))
    r = run("predict", "--poses", odom / "sequences" / "02", "--checkpoint", pose_ckpt, "--out", tmp_path / "b")
    assert r.exit_code == 0, r.stderr
    cam0, _ = TF.read_trajectory(tmp_path / "b" / "02.txt")
    T02 = np.linalg.inv(KO.T_cam_from_cam0(KO.read_calib(odom / "sequences" / "02" / "calib.txt")["P2"]))
    carried = O.accumulate(O.change_frame(O.relative_motions(own), T02))
    np.testing.assert_allclose(carried, cam0, atol=1e-5)
