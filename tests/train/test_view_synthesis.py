"""View synthesis: with the true distance and pose, warping the source reconstructs the target."""

from __future__ import annotations

import numpy as np
import pytest
import torch
import torch.nn.functional as F

from tests.analytic import Scene, relative_pose, render, yaw_pose
from urdn_cli.lut import bake
from urdn_cli.nets import distance_to_depth
from urdn_cli.train.view_synthesis import WarpGeometry, backproject, pixels_to_grid, warp

from .train_cameras import camera

SCENE = Scene(room=(6.0, 2.0, 12.0), freq=0.6, seed=3)
T_TGT = yaw_pose((0.3, 0.1, 0.0), 0.02)
T_SRC = yaw_pose((0.35, 0.05, 0.6), 0.06)


def _pair(cam, rays, valid):
    tgt, dist, _ = render(SCENE, cam, T_TGT, rays, valid)
    src, _, _ = render(SCENE, cam, T_SRC, rays, valid)
    T = torch.tensor(relative_pose(T_TGT, T_SRC), dtype=torch.float32)[None]
    return torch.from_numpy(tgt)[None], torch.from_numpy(src)[None], dist, T


def test_true_depth_and_pose_reconstruct_the_target(any_camera):
    cam = any_camera
    lut = bake(cam, (cam.width, cam.height), scales=1)
    rays, valid = lut.rays(0), lut.valid(0)
    tgt, src, dist, T = _pair(cam, rays, valid)
    geom = WarpGeometry.build(cam, rays, valid)
    out = warp(src, torch.from_numpy(dist).float()[None, None], T, geom, "distance")
    v = out["valid"][0, 0]
    assert v.float().mean() > 0.5  # most of the view is seen from 0.6 m further on
    err = (out["image"][0] - tgt[0]).abs().mean(0)[v]
    identity = (src[0] - tgt[0]).abs().mean(0)[v]
    assert float(err.mean()) < 3e-3, f"{cam.model}: mean photometric error {float(err.mean()):.4f}"
    assert float(err.mean()) < 0.08 * float(identity.mean())
    assert float(torch.quantile(err, 0.99)) < 0.03


def test_wide_fisheye_warps_rays_past_90_degrees():
    cam = camera("polynomial")
    assert cam.fov_deg()["horizontal"] > 189
    lut = bake(cam, (cam.width, cam.height), scales=1)
    rays, valid = lut.rays(0), lut.valid(0)
    tgt, src, dist, T = _pair(cam, rays, valid)
    out = warp(src, torch.from_numpy(dist).float()[None, None], T, WarpGeometry.build(cam, rays, valid), "distance")
    behind = torch.from_numpy(rays[..., 2] < -0.05) & out["valid"][0, 0]
    assert int(behind.sum()) > 20  # rays behind the image plane take part
    err = (out["image"][0] - tgt[0]).abs().mean(0)[behind]
    assert float(err.mean()) < 5e-3


@pytest.mark.parametrize("model", ["rectilinear", "brown_conrady"])
def test_z_depth_path_equals_distance_path(model):
    cam = camera(model)
    lut = bake(cam, (cam.width, cam.height), scales=1)
    rays, valid = lut.rays(0), lut.valid(0)
    tgt, src, dist, T = _pair(cam, rays, valid)
    geom = WarpGeometry.build(cam, rays, valid)
    D = torch.from_numpy(dist).float()[None, None]
    z = distance_to_depth(D, geom.rays)
    a = warp(src, D, T, geom, "distance")
    b = warp(src, z, T, geom, "depth")
    torch.testing.assert_close(a["uv"], b["uv"], atol=2e-3, rtol=0)
    err = (b["image"][0] - tgt[0]).abs().mean(0)[b["valid"][0, 0]]
    assert float(err.mean()) < 3e-3


def test_pixel_centre_normalisation():
    uv = torch.tensor([[0.0, 0.0], [63.0, 47.0], [31.5, 23.5]])
    g = pixels_to_grid(uv, (64, 48))
    torch.testing.assert_close(g, torch.tensor([[-1.0, -1.0], [1.0, 1.0], [0.0, 0.0]]))
    # sampling at integer pixels returns those pixels exactly; at a half pixel the mean of the two
    img = torch.arange(12.0).view(1, 1, 3, 4)
    pts = torch.tensor([[[[2.0, 1.0], [0.5, 0.0]]]])
    s = F.grid_sample(img, pixels_to_grid(pts, (4, 3)), align_corners=True)
    torch.testing.assert_close(s.flatten(), torch.tensor([6.0, 0.5]))


def test_backproject_depth_and_distance():
    rays = torch.tensor([[[0.0, 0.0, 1.0], [0.6, 0.0, 0.8], [1.0, 0.0, 0.0]]])  # (1, 3, 3)
    D = torch.full((1, 1, 1, 3), 2.0)
    X, ok = backproject(D, rays, "distance")
    torch.testing.assert_close(X[0, 0], torch.tensor([[0.0, 0, 2], [1.2, 0, 1.6], [2.0, 0, 0]]))
    assert ok.all()
    X, ok = backproject(D, rays, "depth")
    torch.testing.assert_close(X[0, 0, :2], torch.tensor([[0.0, 0, 2], [1.5, 0, 2]]))
    assert ok[0, 0].tolist() == [True, True, False]


def test_invalid_projection_and_ego_mask_leave_no_nan():
    cam = camera("rectilinear")
    lut = bake(cam, (cam.width, cam.height), scales=1)
    geom = WarpGeometry.build(cam, lut.rays(0), lut.valid(0))
    src = torch.rand(1, 3, 48, 64)
    D = torch.full((1, 1, 48, 64), 1.0, requires_grad=True)
    T = torch.eye(4)[None].clone()
    T[0, 2, 3] = -5.0  # everything ends up behind the source camera
    out = warp(src, D, T, geom, "depth", mask_tgt=torch.ones(1, 1, 48, 64), mask_src=torch.zeros(1, 1, 48, 64))
    assert not out["valid"].any()
    out["image"].sum().backward()
    assert torch.isfinite(out["image"]).all() and torch.isfinite(D.grad).all()
    # the ego mask alone: a source mask of zeros over the left half invalidates samples landing there
    T = torch.eye(4)[None]
    m = torch.ones(1, 1, 48, 64)
    m[..., :32] = 0
    out = warp(src, D.detach(), T, geom, "depth", mask_src=m)
    assert not out["valid"][0, 0, :, :31].any() and out["valid"][0, 0, :, 33:].all()
    np.testing.assert_allclose(out["image"][0, :, :, 40].numpy(), src[0, :, :, 40].numpy(), atol=1e-5)


def test_fused_projection_backward_equals_autograd_through_project(any_camera, monkeypatch):
    """The warp's fused projection (the model's ``project_vjp``) gives the images, masks and
    gradients (depth and pose) of plain autograd through the model's ``project``."""
    from urdn_cli.cameras import MODELS

    cam = any_camera
    lut = bake(cam, (cam.width, cam.height), scales=1)
    geom = WarpGeometry.build(cam, lut.rays(0), lut.valid(0))
    output = "distance" if cam.spec.wide else "depth"
    tgt, src, dist, T = _pair(cam, lut.rays(0), lut.valid(0))
    D0 = torch.from_numpy(dist).float()[None, None] * 1.1 + 0.2  # not the truth: nonzero gradients
    spec = MODELS[cam.model]
    assert spec.has_project_vjp()

    def run():
        D = D0.clone().requires_grad_(True)
        Tg = T.clone().requires_grad_(True)
        out = warp(src, D, Tg, geom, output)
        ((out["image"] - tgt).abs() * out["valid"]).sum().backward()
        return out["image"].detach(), out["valid"], out["uv"].detach(), D.grad, Tg.grad

    fused = run()
    monkeypatch.setattr(spec, "has_project_vjp", classmethod(lambda cls: False))
    plain = run()
    assert torch.equal(fused[1], plain[1]) and fused[1].float().mean() > 0.5
    v = fused[1][:, 0]  # placeholders where invalid may differ (finite, masked)
    torch.testing.assert_close(fused[0].permute(0, 2, 3, 1)[v], plain[0].permute(0, 2, 3, 1)[v], atol=1e-4, rtol=0)
    torch.testing.assert_close(fused[2][v], plain[2][v], atol=1e-3, rtol=0)
    for a, b in zip(fused[3:], plain[3:], strict=True):
        assert torch.isfinite(a).all() and b.abs().max() > 0
        torch.testing.assert_close(a, b, atol=1e-4 * float(b.abs().max()), rtol=1e-3)
