"""An independent reference: Monodepth2's published KITTI ground-truth export and evaluation loop.

Transcribed from Monodepth2 (Godard et al., ICCV 2019), ``kitti_utils.py`` (read_calib_file,
load_velodyne_points, sub2ind, generate_depth_map), ``export_gt_depth.py`` (both of its splits) and
``evaluate_depth.py`` (compute_errors and the per-image loop), with only ``np.int`` -> ``int``.
It does not import urdn. ``generate_depth_map_raw`` is the same loop for the unrectified camera, with
``cv2.projectPoints`` (OpenCV's Brown-Conrady) in place of the rectified P matrix, keeping only the
rays inside the radius where the radial distortion map still grows (beyond it OpenCV folds rays
back into the image: at KITTI's k1 = −0.37 that is θ ≈ 50°, where near points would otherwise
land on top of the scene).
"""

from __future__ import annotations

import os
from collections import Counter

import cv2
import numpy as np

MIN_DEPTH = 1e-3
MAX_DEPTH = 80


def load_velodyne_points(filename):
    points = np.fromfile(filename, dtype=np.float32).reshape(-1, 4)
    points[:, 3] = 1.0  # homogeneous
    return points


def read_calib_file(path):
    float_chars = set("0123456789.e+- ")
    data = {}
    with open(path) as f:
        for line in f.readlines():
            key, value = line.split(":", 1)
            value = value.strip()
            data[key] = value
            if float_chars.issuperset(value):
                try:
                    data[key] = np.array(list(map(float, value.split(" "))))
                except ValueError:
                    pass
    return data


def sub2ind(matrixSize, rowSub, colSub):
    m, n = matrixSize
    return rowSub * (n - 1) + colSub - 1


def _splat(velo_pts_im, im_shape):
    """The tail of generate_depth_map: bounds, image, duplicates (Counter loop)."""
    velo_pts_im[:, 0] = np.round(velo_pts_im[:, 0]) - 1
    velo_pts_im[:, 1] = np.round(velo_pts_im[:, 1]) - 1
    val_inds = (velo_pts_im[:, 0] >= 0) & (velo_pts_im[:, 1] >= 0)
    val_inds = val_inds & (velo_pts_im[:, 0] < im_shape[1]) & (velo_pts_im[:, 1] < im_shape[0])
    velo_pts_im = velo_pts_im[val_inds, :]
    depth = np.zeros((im_shape[:2]))  # noqa: UP034 (as published)
    depth[velo_pts_im[:, 1].astype(int), velo_pts_im[:, 0].astype(int)] = velo_pts_im[:, 2]
    inds = sub2ind(depth.shape, velo_pts_im[:, 1], velo_pts_im[:, 0])
    dupe_inds = [item for item, count in Counter(inds).items() if count > 1]
    for dd in dupe_inds:
        pts = np.where(inds == dd)[0]
        x_loc = int(velo_pts_im[pts[0], 0])
        y_loc = int(velo_pts_im[pts[0], 1])
        depth[y_loc, x_loc] = velo_pts_im[pts, 2].min()
    depth[depth < 0] = 0
    return depth


def generate_depth_map(calib_dir, velo_filename, cam=2, vel_depth=False):
    cam2cam = read_calib_file(os.path.join(calib_dir, "calib_cam_to_cam.txt"))
    velo2cam = read_calib_file(os.path.join(calib_dir, "calib_velo_to_cam.txt"))
    velo2cam = np.hstack((velo2cam["R"].reshape(3, 3), velo2cam["T"][..., np.newaxis]))
    velo2cam = np.vstack((velo2cam, np.array([0, 0, 0, 1.0])))
    im_shape = cam2cam["S_rect_02"][::-1].astype(np.int32)
    R_cam2rect = np.eye(4)
    R_cam2rect[:3, :3] = cam2cam["R_rect_00"].reshape(3, 3)
    P_rect = cam2cam["P_rect_0" + str(cam)].reshape(3, 4)
    P_velo2im = np.dot(np.dot(P_rect, R_cam2rect), velo2cam)
    velo = load_velodyne_points(velo_filename)
    velo = velo[velo[:, 0] >= 0, :]
    velo_pts_im = np.dot(P_velo2im, velo.T).T
    velo_pts_im[:, :2] = velo_pts_im[:, :2] / velo_pts_im[:, 2][..., np.newaxis]
    if vel_depth:
        velo_pts_im[:, 2] = velo[:, 0]
    return _splat(velo_pts_im, im_shape)


def generate_depth_map_raw(calib_dir, velo_filename, cam=2):
    """Unrectified camera ``cam``: LiDAR -> camera 00 -> [R_0c | T_0c] -> cv2.projectPoints(K, D);
    depth = camera z; same rounding and duplicate handling as generate_depth_map."""
    cam2cam = read_calib_file(os.path.join(calib_dir, "calib_cam_to_cam.txt"))
    velo2cam = read_calib_file(os.path.join(calib_dir, "calib_velo_to_cam.txt"))
    velo2cam = np.hstack((velo2cam["R"].reshape(3, 3), velo2cam["T"][..., np.newaxis]))
    velo2cam = np.vstack((velo2cam, np.array([0, 0, 0, 1.0])))
    c = "0" + str(cam)
    cam_from_00 = np.eye(4)
    cam_from_00[:3, :3] = cam2cam["R_" + c].reshape(3, 3)
    cam_from_00[:3, 3] = cam2cam["T_" + c]
    im_shape = cam2cam["S_" + c][::-1].astype(np.int32)
    K = cam2cam["K_" + c].reshape(3, 3)
    D = cam2cam["D_" + c]
    velo = load_velodyne_points(velo_filename)
    pts = np.dot(np.dot(cam_from_00, velo2cam), velo.T).T[:, :3]
    pts = pts[pts[:, 2] > 0]
    # cv2.projectPoints folds rays beyond the radius where r·(1 + k1r² + k2r⁴ + k3r⁶) stops growing
    # back into the image; drop them: r² below the first positive root s of 1 + 3k1 s + 5k2 s² + 7k3 s³.
    roots = np.roots([7 * D[4], 5 * D[1], 3 * D[0], 1.0])
    s_max = min([r.real for r in roots if abs(r.imag) < 1e-12 and r.real > 0], default=np.inf)
    r2 = (pts[:, 0] ** 2 + pts[:, 1] ** 2) / pts[:, 2] ** 2
    pts = pts[r2 < s_max]
    uv, _ = cv2.projectPoints(pts.reshape(-1, 1, 3), np.zeros(3), np.zeros(3), K, D)
    velo_pts_im = np.concatenate([uv.reshape(-1, 2), pts[:, 2:3]], 1)
    return _splat(velo_pts_im, im_shape)


def export_gt_depths(lines, data_path, raw=False):
    """export_gt_depth.py for the eigen split: one float32 map per split line."""
    gt_depths = []
    for line in lines:
        folder, frame_id, _ = line.split()
        frame_id = int(frame_id)
        calib_dir = os.path.join(data_path, folder.split("/")[0])
        velo_filename = os.path.join(data_path, folder, "velodyne_points/data", f"{frame_id:010d}.bin")
        if raw:
            gt_depth = generate_depth_map_raw(calib_dir, velo_filename, 2)
        else:
            gt_depth = generate_depth_map(calib_dir, velo_filename, 2, True)
        gt_depths.append(gt_depth.astype(np.float32))
    return gt_depths


def export_gt_depths_benchmark(lines, data_path):
    """export_gt_depth.py for the eigen_benchmark split: KITTI's annotated depth of camera 02 (the PNG read
    with PIL, as published), / 256, as float32; one map per split line."""
    from PIL import Image as pil

    gt_depths = []
    for line in lines:
        folder, frame_id, _ = line.split()
        frame_id = int(frame_id)
        gt_depth_path = os.path.join(data_path, folder, "proj_depth", "groundtruth", "image_02",
                                     "{:010d}.png".format(frame_id))  # noqa: UP032 (as published)
        gt_depth = np.array(pil.open(gt_depth_path)).astype(np.float32) / 256
        gt_depths.append(gt_depth.astype(np.float32))
    return gt_depths


def compute_errors(gt, pred):
    thresh = np.maximum((gt / pred), (pred / gt))
    a1 = (thresh < 1.25).mean()
    a2 = (thresh < 1.25**2).mean()
    a3 = (thresh < 1.25**3).mean()
    rmse = (gt - pred) ** 2
    rmse = np.sqrt(rmse.mean())
    rmse_log = (np.log(gt) - np.log(pred)) ** 2
    rmse_log = np.sqrt(rmse_log.mean())
    abs_rel = np.mean(np.abs(gt - pred) / gt)
    sq_rel = np.mean(((gt - pred) ** 2) / gt)
    return abs_rel, sq_rel, rmse, rmse_log, a1, a2, a3


def evaluate(gt_depths, pred_disps, eval_split="eigen", median_scaling=True, min_depth=MIN_DEPTH,
             max_depth=MAX_DEPTH, return_ratios=False):
    """evaluate_depth.py's loop on disparities ``pred_disps`` (N, h, w); returns the 7 mean errors
    (and, with ``return_ratios``, the printed ``med`` and ``std`` of the median-scaling ratios)."""
    errors = []
    ratios = []
    for i in range(pred_disps.shape[0]):
        gt_depth = gt_depths[i]
        gt_height, gt_width = gt_depth.shape[:2]
        pred_disp = pred_disps[i]
        pred_disp = cv2.resize(pred_disp, (gt_width, gt_height))
        pred_depth = 1 / pred_disp
        if eval_split == "eigen":
            mask = np.logical_and(gt_depth > min_depth, gt_depth < max_depth)
            crop = np.array([0.40810811 * gt_height, 0.99189189 * gt_height,
                             0.03594771 * gt_width, 0.96405229 * gt_width]).astype(np.int32)
            crop_mask = np.zeros(mask.shape)
            crop_mask[crop[0]:crop[1], crop[2]:crop[3]] = 1
            mask = np.logical_and(mask, crop_mask)
        else:
            mask = gt_depth > 0
        pred_depth = pred_depth[mask]
        gt_depth = gt_depth[mask]
        if median_scaling:
            ratio = np.median(gt_depth) / np.median(pred_depth)
            ratios.append(ratio)
            pred_depth *= ratio
        pred_depth[pred_depth < min_depth] = min_depth
        pred_depth[pred_depth > max_depth] = max_depth
        errors.append(compute_errors(gt_depth, pred_depth))
    mean_errors = np.array(errors).mean(0)
    if return_ratios:
        ratios = np.array(ratios)
        med = np.median(ratios)
        return mean_errors, med, np.std(ratios / med)
    return mean_errors
