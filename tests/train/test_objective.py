"""The objective's named stages (``train/objective.py``) on an analytic scene whose depth and poses are
known: with the true D and T each stage reconstructs its target and the cross-sequence consistency
is near zero; a wrong pose does neither; and ``compute_tensors``' loss is the weighted sum of the stage terms."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from tests.analytic import Scene, SceneDataset, render, yaw_pose
from urdn_cli.lut import bake
from urdn_cli.nets import DepthNet, PoseNet
from urdn_cli.train import objective as O
from urdn_cli.train.trainer import collate
from urdn_cli.train.view_synthesis import WarpGeometry

from .train_cameras import camera, rect64

STEP = 0.6  # metres between frames, along the camera's forward axis


def _true_scale(cam, T_a: np.ndarray, T_b: np.ndarray):
    """Frames t−1, t, t+1 of a camera driving forward, their true distances, and ``ScaleInputs`` and
    ``Poses`` built from the poses ``T_a`` (≈ T_{t←t−1}) and ``T_b`` (≈ T_{t+1←t})."""
    lut = bake(cam, (cam.width, cam.height), scales=1)
    rays, valid = lut.rays(0), lut.valid(0)
    g = WarpGeometry.build(cam, rays, valid)
    scene = Scene(room=(5.0, 2.0, 40.0), spheres=((0.8, 0.5, 8.0, 1.2),), seed=3)
    frames, dists = [], []
    for k in (-1, 0, 1):
        img, dist, _ = render(scene, cam, yaw_pose((0.3, 0.0, -12.0 + k * STEP)), rays, valid)
        frames.append(torch.from_numpy(img)[None])
        dists.append(torch.from_numpy(np.where(valid, dist, 1.0).astype(np.float32))[None, None])
    D = torch.cat(dists, 0)  # (3B, 1, H, W), B = 1: frame-major as run_networks stacks them
    ego = torch.ones(1, 1, cam.height, cam.width)
    x = O.ScaleInputs(geom=g, frames=frames, ego=ego, ego_w=None, ident_valid=g.ray_valid_b & (ego > 0.5),
                      metres=D, native=D, stacked=True, B=1)
    yes = torch.ones(1, 1, 1, 1, dtype=torch.bool)
    p = O.Poses(torch.from_numpy(T_a).float()[None], torch.from_numpy(T_b).float()[None],
                torch.ones(1, 2, dtype=torch.bool), yes, yes, ())
    return x, p


def _poses():
    """The true T_{t←t−1} and T_{t+1←t} from the camera-to-world poses (points of the earlier camera
    into the later one's frame)."""
    T_w = [yaw_pose((0.3, 0.0, -12.0 + k * STEP)) for k in (-1, 0, 1)]
    return np.linalg.inv(T_w[1]) @ T_w[0], np.linalg.inv(T_w[2]) @ T_w[1]


@pytest.mark.parametrize("model", ["rectilinear", "polynomial"])  # a pinhole, and the 190° fisheye
def test_true_depth_and_poses_make_every_stage_agree(model):
    cam = rect64() if model == "rectilinear" else camera("polynomial")
    s = O.ObjectiveSettings.of(output="distance", automask=False, clipping=False)
    T_a, T_b = _poses()
    assert np.allclose(T_a[:3, 3], [0, 0, -STEP]) and np.allclose(T_b, T_a)  # moving forward: points come nearer
    x, p = _true_scale(cam, T_a, T_b)
    fwd, n_fwd, mask, warps = O.forward_sequence(x, p, s)
    bwd, n_bwd, bwarps = O.backward_sequence(x, p, s, x.frames[1])
    consist = O.cross_sequence_consistency(warps + bwarps, s.output)
    assert int(n_fwd) > 0.5 * cam.width * cam.height and int(n_bwd) > 0.5 * cam.width * cam.height
    assert mask.shape == (1, 1, cam.height, cam.width)
    # the same stages with poses 0.5 m off sideways and down (in a box room a point moved along z stays
    # on its side wall or the floor: only a move across them shows in every term)
    off = np.eye(4)
    off[:3, 3] = [0.4, 0.3, 0.0]
    xw, pw = _true_scale(cam, off @ T_a, off @ T_b)
    fwd_w, *_ = O.forward_sequence(xw, pw, s)
    bwd_w, _, bwarps_w = O.backward_sequence(xw, pw, s, xw.frames[1])
    assert float(fwd) < 0.25 * float(fwd_w), (float(fwd), float(fwd_w))
    assert float(bwd) < 0.25 * float(bwd_w), (float(bwd), float(bwd_w))
    # the D each warp sees is the source frame's own D: the consistency term vanishes with the truth
    # (to within the bilinear sampling of D across silhouettes: a few cm of metres-deep scenes)
    err = [float(v) for v, k in consist]
    assert all(k > 0 for _, k in consist) and max(err) < 0.1, err
    wrong = O.cross_sequence_consistency(bwarps_w, s.output)
    assert min(float(v) for v, _ in wrong) > 3 * max(err), ([float(v) for v, _ in wrong], err)
    smooth = O.smoothness_term(x, s)
    assert smooth.shape == () and 0 < float(smooth) < 1


def test_the_loss_is_the_weighted_sum_of_the_stage_terms():
    cam = rect64()
    lut = bake(cam, (64, 32), scales=4)
    geoms = [WarpGeometry.build(cam if n == 0 else cam.scaled(*lut.scale_size(n)), lut.rays(n), lut.valid(n))
             for n in range(4)]
    ds = SceneDataset(cam, n=2, seed=3)
    batch = collate([ds[i] for i in range(2)])
    torch.manual_seed(0)
    depth, pose = DepthNet(18, "depth"), PoseNet(18)
    for kw in ({}, {"resolution": "native", "cross_sequence": False}, {"backward_sequence": False}):
        s = O.ObjectiveSettings.of(**kw)
        with torch.no_grad():
            t = O.compute(batch, depth, pose, geoms[0], s, None, geoms)["terms"]
        assert t["loss"] == pytest.approx(t["photo"] + t["photo_bwd"] + s.loss.smoothness * t["smooth"]
                                          + s.loss.consistency * t["consist"], rel=1e-5), kw
        assert (t["photo_bwd"] == 0) == (not s.ablation.backward_sequence), kw
        assert (t["consist"] == 0) == (not s.ablation.cross_sequence), kw
        assert t["photo"] > 0 and t["smooth"] > 0
