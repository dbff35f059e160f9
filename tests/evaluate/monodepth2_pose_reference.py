"""An independent reference: Monodepth2's ``evaluate_pose.py`` (Godard et al., ICCV 2019; ``dump_xyz`` and
``compute_ate`` from SfMLearner), transcribed with its loop over ``num_frames - 1`` snippets, and
Monodepth2's ``layers.transformation_from_parameters`` (axis-angle and translation -> 4x4, written here in
NumPy from its ``rot_from_axisangle`` / ``get_translation_matrix``). It does not import urdn."""

from __future__ import annotations

import numpy as np


def dump_xyz(source_to_target_transformations):
    xyzs = []
    cam_to_world = np.eye(4)
    xyzs.append(cam_to_world[:3, 3])
    for source_to_target_transformation in source_to_target_transformations:
        cam_to_world = np.dot(cam_to_world, source_to_target_transformation)
        xyzs.append(cam_to_world[:3, 3])
    return xyzs


def compute_ate(gtruth_xyz, pred_xyz_o):
    offset = gtruth_xyz[0] - pred_xyz_o[0]
    pred_xyz = pred_xyz_o + offset[None, :]
    scale = np.sum(gtruth_xyz * pred_xyz) / np.sum(pred_xyz ** 2)
    alignment_error = pred_xyz * scale - gtruth_xyz
    rmse = np.sqrt(np.sum(alignment_error ** 2)) / gtruth_xyz.shape[0]
    return rmse


def rot_from_axisangle(vec):
    angle = np.linalg.norm(vec)
    axis = vec / (angle + 1e-7)
    ca, sa = np.cos(angle), np.sin(angle)
    C = 1 - ca
    x, y, z = axis
    xs, ys, zs = x * sa, y * sa, z * sa
    xC, yC, zC = x * C, y * C, z * C
    xyC, yzC, zxC = x * yC, y * zC, z * xC
    rot = np.zeros((4, 4))
    rot[0, 0] = x * xC + ca
    rot[0, 1] = xyC - zs
    rot[0, 2] = zxC + ys
    rot[1, 0] = xyC + zs
    rot[1, 1] = y * yC + ca
    rot[1, 2] = yzC - xs
    rot[2, 0] = zxC - ys
    rot[2, 1] = yzC + xs
    rot[2, 2] = z * zC + ca
    rot[3, 3] = 1
    return rot


def transformation_from_parameters(axisangle, translation):
    R = rot_from_axisangle(axisangle)
    T = np.eye(4)
    T[:3, 3] = translation
    return np.dot(T, R)  # invert=False: M = T @ R


def evaluate_pose(gt_global_poses_3x4, pred_poses):
    """Monodepth2's loop: ``gt_global_poses`` (N, 3, 4) as loaded from ``poses/NN.txt``, ``pred_poses``
    (N - 1, 4, 4) the network's transformations; returns the list of ATEs."""
    gt_global_poses = np.concatenate((gt_global_poses_3x4, np.zeros((gt_global_poses_3x4.shape[0], 1, 4))), 1)
    gt_global_poses[:, 3, 3] = 1
    gt_xyzs = gt_global_poses[:, :3, 3]
    gt_local_poses = []
    for i in range(1, len(gt_global_poses)):
        gt_local_poses.append(np.linalg.inv(np.dot(np.linalg.inv(gt_global_poses[i - 1]), gt_global_poses[i])))
    ates = []
    num_frames = gt_xyzs.shape[0]
    track_length = 5
    for i in range(0, num_frames - 1):
        local_xyzs = np.array(dump_xyz(pred_poses[i:i + track_length - 1]))
        gt_local_xyzs = np.array(dump_xyz(gt_local_poses[i:i + track_length - 1]))
        ates.append(compute_ate(gt_local_xyzs, local_xyzs))
    return ates


# ---- the KITTI odometry devkit's evaluate_odometry.cpp (calcSequenceErrors and its helpers), transcribed
# in NumPy float64 (the devkit computes in float); lengths 100..800 m, a segment from every 10th frame
LENGTHS = [100, 200, 300, 400, 500, 600, 700, 800]


def trajectoryDistances(poses):
    dist = [0.0]
    for i in range(1, len(poses)):
        P1, P2 = poses[i - 1], poses[i]
        dx, dy, dz = P1[0, 3] - P2[0, 3], P1[1, 3] - P2[1, 3], P1[2, 3] - P2[2, 3]
        dist.append(dist[i - 1] + np.sqrt(dx * dx + dy * dy + dz * dz))
    return dist


def lastFrameFromSegmentLength(dist, first_frame, len_):
    for i in range(first_frame, len(dist)):
        if dist[i] > dist[first_frame] + len_:
            return i
    return -1


def rotationError(pose_error):
    a, b, c = pose_error[0, 0], pose_error[1, 1], pose_error[2, 2]
    d = 0.5 * (a + b + c - 1.0)
    return np.arccos(max(min(d, 1.0), -1.0))


def translationError(pose_error):
    return np.sqrt(pose_error[0, 3] ** 2 + pose_error[1, 3] ** 2 + pose_error[2, 3] ** 2)


def calcSequenceErrors(poses_gt, poses_result):
    err = []
    step_size = 10
    dist = trajectoryDistances(poses_gt)
    for first_frame in range(0, len(poses_gt), step_size):
        for len_ in LENGTHS:
            last_frame = lastFrameFromSegmentLength(dist, first_frame, len_)
            if last_frame == -1:
                continue
            pose_delta_gt = np.linalg.inv(poses_gt[first_frame]) @ poses_gt[last_frame]
            pose_delta_result = np.linalg.inv(poses_result[first_frame]) @ poses_result[last_frame]
            pose_error = np.linalg.inv(pose_delta_result) @ pose_delta_gt
            r_err, t_err = rotationError(pose_error), translationError(pose_error)
            num_frames = float(last_frame - first_frame + 1)
            speed = len_ / (0.1 * num_frames)
            err.append((first_frame, r_err / len_, t_err / len_, len_, speed))
    return err


def saveStats_means(err):
    """The devkit's summary: t_err and r_err averaged over every segment (reported as % and deg/m; x100 for
    deg/100 m)."""
    t = sum(e[2] for e in err) / len(err)
    r = sum(e[1] for e in err) / len(err)
    return t, r
