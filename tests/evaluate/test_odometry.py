"""Visual odometry metrics (``evaluate/odometry.py``) against an independent transcription of Monodepth2's
``evaluate_pose.py`` and against the KITTI devkit's t_err / r_err computed by hand on known trajectories."""

from __future__ import annotations

import math

import numpy as np
import pytest
import torch

from tests.evaluate import monodepth2_pose_reference as M2
from urdn_cli.data import trajectory_files as TF
from urdn_cli.errors import UserError
from urdn_cli.evaluate import odometry as O
from urdn_cli.nets.pose import pose_matrix


def _random_trajectory(n: int, seed: int) -> tuple[np.ndarray, np.ndarray]:
    """Camera-to-world poses (n, 4, 4) of a car-like drive, and the (axis-angle, translation) of each step."""
    rng = np.random.default_rng(seed)
    params = np.concatenate([rng.normal(0, 0.02, (n - 1, 3)), rng.normal(0, 0.05, (n - 1, 3))], 1)
    params[:, 5] += 1.0  # forward along z, about a metre a frame
    motions = np.stack([M2.transformation_from_parameters(p[:3], p[3:]) for p in params])
    return O.accumulate(motions), params


def test_urdn_pose_matrix_is_monodepth2s_transformation():
    """The pose network's (axis-angle, translation) become the same 4x4 as Monodepth2's (invert=False)."""
    rng = np.random.default_rng(3)
    aa, tr = rng.normal(0, 0.3, (6, 3)), rng.normal(0, 1.0, (6, 3))
    ours = pose_matrix(torch.tensor(aa), torch.tensor(tr)).numpy()
    ref = np.stack([M2.transformation_from_parameters(a, t) for a, t in zip(aa, tr, strict=True)])
    np.testing.assert_allclose(ours, ref, atol=1e-6)


def test_snippet_ate_agrees_with_monodepth2_evaluate_pose():
    """Fixed inputs: a 40-frame ground truth and network outputs at 0.6 of its scale with noise; urdn's ATE of
    the accumulated trajectory (what ``urdn predict --poses`` writes) is Monodepth2's, snippet by snippet."""
    gt, _ = _random_trajectory(40, 0)
    rng = np.random.default_rng(1)
    pred_params = np.concatenate([rng.normal(0, 0.02, (39, 3)), rng.normal(0, 0.05, (39, 3))], 1)
    pred_params[:, 5] += 0.6
    pred_local = np.stack([M2.transformation_from_parameters(p[:3], p[3:]) for p in pred_params])
    ref = np.array(M2.evaluate_pose(gt[:, :3, :4], pred_local))
    ours = O.snippet_ates(O.relative_motions(gt), O.relative_motions(O.accumulate(pred_local)))
    assert ours.shape == ref.shape == (39,)
    np.testing.assert_allclose(ours, ref, atol=1e-6, rtol=0)
    rep = O.evaluate_trajectory(gt, O.accumulate(pred_local))
    assert rep["ate"]["mean"] == pytest.approx(np.mean(ref), abs=1e-6)
    assert rep["ate"]["std"] == pytest.approx(np.std(ref), abs=1e-6)
    assert rep["snippets"] == 39 and rep["frames"] == 40
    assert 0.5 < rep["scale"] < 2.5  # the prediction is at ~0.6 of the truth: the factor is ~1/0.6
    assert rep["ate_metric"]["mean"] > 3 * rep["ate"]["mean"]  # unaligned, the scale error shows


def test_ate_of_a_doubled_straight_line_by_hand():
    """Straight line, 1 m a frame; prediction twice as long. Aligned: 0. Unaligned: each snippet's error is
    sqrt(sum |g_j|^2) / n with positions 0, 1, ..., n - 1 m: sqrt(30)/5 for full snippets, then sqrt(14)/4,
    sqrt(5)/3, 1/2 for the last three."""
    n = 10
    gt = np.stack([np.eye(4) for _ in range(n)])
    gt[:, 2, 3] = np.arange(n)
    pred = gt.copy()
    pred[:, 2, 3] *= 2.0
    aligned = O.snippet_ates(O.relative_motions(gt), O.relative_motions(pred), align=True)
    metric = O.snippet_ates(O.relative_motions(gt), O.relative_motions(pred), align=False)
    np.testing.assert_allclose(aligned, 0.0, atol=1e-12)
    expected = [math.sqrt(30) / 5] * 6 + [math.sqrt(14) / 4, math.sqrt(5) / 3, 0.5]
    np.testing.assert_allclose(metric, expected, rtol=1e-12)
    rep = O.evaluate_trajectory(gt, pred)
    assert rep["scale"] == pytest.approx(0.5)
    assert rep["ate_metric"]["mean"] == pytest.approx(np.mean(expected))


def _line(n: int, step: float = 1.0) -> np.ndarray:
    P = np.stack([np.eye(4) for _ in range(n)])
    P[:, 2, 3] = step * np.arange(n)
    return P


#: segments of the devkit on a 1000-frame, 1 m-a-frame line (frames 0..999, starts every 10th frame): a
#: segment of L from frame f ends at the first frame beyond f + L, f + L + 1, so it exists for f <= 998 - L:
#: 90 starts for 100 m (0..890), 80 for 200 m, ..., 20 for 800 m; each spans L + 1 metres
_COUNTS = {100: 90, 200: 80, 300: 70, 400: 60, 500: 50, 600: 40, 700: 30, 800: 20}
_MEAN_SPAN = sum(c * (L + 1) / L for L, c in _COUNTS.items()) / sum(_COUNTS.values())


def test_kitti_t_err_of_a_constant_scale_error_by_hand():
    """A prediction 10 % too long: each segment's error pose is a translation of 0.1 (L + 1) m, t_err of
    0.1 (L + 1) / L; the mean over the 440 segments, in %, is 10 * mean((L + 1) / L); r_err 0."""
    gt = _line(1000)
    pred = _line(1000, 1.1)
    errs = O.kitti_errors(gt, pred)
    assert len(errs) == 440
    assert {L: sum(e["length"] == L for e in errs) for L in _COUNTS} == _COUNTS
    s = O.kitti_summary(errs)
    assert s["segments"] == 440
    assert s["t_err"] == pytest.approx(10.0 * _MEAN_SPAN, rel=1e-9)
    assert s["t_err"] == pytest.approx(10.0 * (1 + (90 / 100 + 80 / 200 + 70 / 300 + 60 / 400 + 50 / 500 + 40 / 600
                                                     + 30 / 700 + 20 / 800) / 440), rel=1e-9)
    assert s["r_err"] == pytest.approx(0.0, abs=1e-9)
    assert O.kitti_summary(O.kitti_errors(gt, gt)) == {"t_err": 0.0, "r_err": 0.0, "segments": 440}


def test_kitti_r_err_of_a_constant_yaw_drift_by_hand():
    """The prediction turns 1 mrad a frame about y where the truth goes straight: over a segment of L + 1
    frames the error rotation is (L + 1) mrad, r_err = 1e-3 (L + 1) / L rad/m; in deg/100 m the mean is
    1e-3 * 180/pi * 100 * mean((L + 1) / L)."""
    gt = _line(1000)
    w = 1e-3
    c, s_ = math.cos(w), math.sin(w)
    step = np.array([[c, 0, s_, 0], [0, 1, 0, 0], [-s_, 0, c, 0], [0, 0, 0, 1]], dtype=np.float64)
    step[2, 3] = 1.0
    pred = O.accumulate(np.stack([np.linalg.inv(step)] * 999))
    s = O.kitti_summary(O.kitti_errors(gt, pred))
    assert s["r_err"] == pytest.approx(w * 180 / math.pi * 100 * _MEAN_SPAN, rel=1e-6)


def test_kitti_errors_agree_with_the_devkits_transcription():
    """A 1200-frame drive with turns, and a prediction with noise and a 3 % scale error: every segment's
    errors and the summary as the devkit's calcSequenceErrors computes them (transcribed), to 1e-9."""
    gt, _ = _random_trajectory(1200, 11)
    rng = np.random.default_rng(12)
    noisy = []
    for T in O.relative_motions(gt):
        E = M2.transformation_from_parameters(rng.normal(0, 2e-3, 3), rng.normal(0, 0.02, 3))
        T = T.copy()
        T[:3, 3] *= 1.03
        noisy.append(E @ T)
    pred = O.accumulate(np.stack(noisy))
    ref = M2.calcSequenceErrors(list(gt), list(pred))
    ours = O.kitti_errors(gt, pred)
    assert len(ours) == len(ref) > 300
    for o, r in zip(ours, ref, strict=True):
        assert (o["first"], o["length"]) == (r[0], r[3])
        assert o["r_err"] == pytest.approx(r[1], rel=1e-9, abs=1e-15)
        assert o["t_err"] == pytest.approx(r[2], rel=1e-9)
        assert o["speed"] == pytest.approx(r[4], rel=1e-12)
    t, r = M2.saveStats_means(ref)
    s = O.kitti_summary(ours)
    assert s["t_err"] == pytest.approx(100 * t, rel=1e-9) and s["r_err"] == pytest.approx(r * 180 / math.pi * 100,
                                                                                          rel=1e-9)
    assert 1.0 < s["t_err"] < 30.0


def test_short_sequences_have_no_kitti_segment():
    s = O.kitti_summary(O.kitti_errors(_line(50), _line(50)))
    assert s == {"t_err": None, "r_err": None, "segments": 0}


def test_change_frame_is_the_rigidly_mounted_cameras_motion():
    gt, _ = _random_trajectory(12, 5)
    T_ba = np.eye(4)
    T_ba[:3, 3] = (0.06, -0.01, 0.02)
    T_ba[:3, :3] = M2.rot_from_axisangle(np.array([0.01, 0.2, -0.03]))[:3, :3]
    P_b = gt @ np.linalg.inv(T_ba)
    np.testing.assert_allclose(O.change_frame(O.relative_motions(gt), T_ba), O.relative_motions(P_b), atol=1e-12)


def test_trajectory_files_round_trip(tmp_path):
    gt, _ = _random_trajectory(15, 2)
    kitti = tmp_path / "09.txt"
    kitti.write_text(TF.kitti_poses_text(gt))
    assert len(kitti.read_text().splitlines()[0].split()) == 12
    P, t = TF.read_trajectory(kitti)
    assert t is None
    np.testing.assert_allclose(P, gt, rtol=1e-6, atol=1e-6)
    tum = tmp_path / "09.tum"
    times = np.arange(15) * 0.1036
    tum.write_text(TF.tum_text(gt, times))
    P2, t2 = TF.read_trajectory(tum)
    np.testing.assert_allclose(P2, gt, atol=1e-8)
    np.testing.assert_allclose(t2, times, atol=1e-9)


def test_quaternion_of_a_quarter_turn_about_z():
    R = np.array([[0.0, -1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 1.0]])
    from urdn_cli.calib._values import matrix_to_quat, quat_to_matrix

    np.testing.assert_allclose(matrix_to_quat(R), [0, 0, math.sqrt(0.5), math.sqrt(0.5)], atol=1e-12)
    np.testing.assert_allclose(quat_to_matrix(matrix_to_quat(R)), R, atol=1e-12)
    # a half turn about x (trace −1: the branch where w is 0) and its sign convention w ≥ 0
    Rx = np.diag([1.0, -1.0, -1.0])
    np.testing.assert_allclose(matrix_to_quat(Rx), [1, 0, 0, 0], atol=1e-12)


@pytest.mark.parametrize("text, problem", [("1 2 3\n", "line 1: expected 12 numbers"),
                                           ("a b c\n", "line 1: not numbers"), ("# only a comment\n", "holds no pose"),
                                           (" ".join(["0"] * 12) + "\n" + " ".join(["0"] * 8) + "\n", "line 2")])
def test_bad_trajectory_files_are_one_line(tmp_path, text, problem):
    p = tmp_path / "poses.txt"
    p.write_text(text)
    with pytest.raises(UserError, match=problem) as e:
        TF.read_trajectory(p)
    assert str(p) in str(e.value) and "\n" not in str(e.value)


def test_step_displacements_are_trainings_rule():
    # constant 10 m/s for 0.1 s steps: 1 m a step; a ramp v = t: ½·(t_i + t_{i+1})·Δt, exact for a ramp
    t = np.array([0.0, 0.1, 0.2, 0.35])
    np.testing.assert_allclose(O.step_displacements(t, np.array([0.0, 1.0]), np.array([10.0, 10.0])),
                               [1.0, 1.0, 1.5])
    np.testing.assert_allclose(O.step_displacements(t, np.array([0.0, 1.0]), np.array([0.0, 1.0])),
                               [0.005, 0.015, 0.04125])
    with pytest.raises(ValueError, match="the frames span 0.000–0.350 s, the speed 0.100–1.000 s"):
        O.step_displacements(t, np.array([0.1, 1.0]), np.array([1.0, 1.0]))


def test_scaled_translations_recover_a_trajectory_of_unknown_scale():
    # a curving ground-truth drive; a "network" with the right directions and rotations but arbitrary lengths
    rng = np.random.default_rng(3)
    yaw = np.cumsum(rng.uniform(-0.05, 0.05, 40))
    pos = np.cumsum(np.stack([np.cos(yaw), 0.02 * rng.standard_normal(40), np.sin(yaw)], 1), 0)
    poses = np.tile(np.eye(4), (40, 1, 1))
    for i, (a, p) in enumerate(zip(yaw, pos, strict=True)):
        c, s = math.cos(a), math.sin(a)
        poses[i, :3, :3] = [[c, 0, -s], [0, 1, 0], [s, 0, c]]
        poses[i, :3, 3] = p
    gt = O.relative_motions(poses)
    lengths = np.linalg.norm(gt[:, :3, 3], axis=1)
    wrong = O.scale_translations(gt, lengths * rng.uniform(0.001, 0.01, len(lengths)))  # ~mm, as untrained
    fixed = O.scale_translations(wrong, lengths)
    np.testing.assert_allclose(fixed, gt, atol=1e-12)  # rotation and direction kept, length set
    # accumulated: the metric ATE of the fixed trajectory is zero, that of the unscaled one is metres
    traj = O.accumulate(fixed)  # from P_0 = I: the drive in the first camera's frame
    np.testing.assert_allclose(traj, np.linalg.inv(poses[0]) @ poses, atol=1e-9)
    assert np.linalg.norm(O.accumulate(wrong)[-1, :3, 3]) < 0.5
    zero = O.scale_translations(np.eye(4)[None], np.array([2.0]))
    np.testing.assert_array_equal(zero, np.eye(4)[None])  # no direction: stays still
