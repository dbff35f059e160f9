"""Mixed batches: every sample is warped with its own calibration's rays and projection."""

from __future__ import annotations

import torch

from tests.analytic import Scene, relative_pose, render, yaw_pose
from urdn_cli.cameras import create
from urdn_cli.lut import bake
from urdn_cli.train.table_bank import TableBank
from urdn_cli.train.view_synthesis import BatchGeometry, WarpGeometry, warp

from .train_cameras import camera

SCENE = Scene(room=(6.0, 2.0, 12.0), freq=0.6, seed=3)
T_TGT = yaw_pose((0.3, 0.1, 0.0), 0.02)
T_SRC = yaw_pose((0.35, 0.05, 0.6), 0.06)


def _cameras():
    """Three 64×48 calibrations: two pinholes 6 % apart in focal length and principal point, and a fisheye."""
    a = create("rectilinear", width=64, height=48, name="a", fx=40.0, fy=40.0, cx=31.5, cy=23.5)
    b = create("rectilinear", width=64, height=48, name="b", fx=42.4, fy=42.4, cx=33.4, cy=22.1)
    return [a, b, camera("double_sphere")]


def _sample(cam):
    lut = bake(cam, (cam.width, cam.height), scales=1)
    rays, valid = lut.rays(0), lut.valid(0)
    tgt, dist, _ = render(SCENE, cam, T_TGT, rays, valid)
    src, _, _ = render(SCENE, cam, T_SRC, rays, valid)
    return (WarpGeometry.build(cam, rays, valid), torch.from_numpy(tgt), torch.from_numpy(src),
            torch.from_numpy(dist).float()[None])


def _errors(out, tgt):
    """Mean photometric error of every sample over its valid pixels -> (B,)."""
    v = out["valid"][:, 0]
    err = (out["image"] - tgt).abs().mean(1)
    return torch.stack([err[b][v[b]].mean() for b in range(len(err))])


def test_each_sample_is_warped_with_its_own_calibration():
    geoms, tgts, srcs, dists = zip(*[_sample(c) for c in _cameras()], strict=True)
    tgt, src, D = torch.stack(tgts), torch.stack(srcs), torch.stack(dists)
    T = torch.tensor(relative_pose(T_TGT, T_SRC), dtype=torch.float32)[None].repeat(3, 1, 1)
    own = warp(src, D, T, BatchGeometry.select(list(geoms), [0, 1, 2]), "distance")
    e_own = _errors(own, tgt)
    assert float(e_own.max()) < 3e-3, e_own
    # the mixed batch gives each sample exactly what the one-camera path gives it
    for b, g in enumerate(geoms):
        alone = warp(src[b:b + 1], D[b:b + 1], T[b:b + 1], g, "distance")
        torch.testing.assert_close(own["image"][b], alone["image"][0], atol=1e-6, rtol=0)
        assert torch.equal(own["valid"][b], alone["valid"][0])
    # another sample's rays and projection: clearly worse (the pinholes differ by 6 %, the fisheye by a model)
    swapped = warp(src, D, T, BatchGeometry.select(list(geoms), [1, 0, 0]), "distance")
    e_sw = _errors(swapped, tgt)
    assert bool((e_sw > 3 * e_own).all()), (e_own, e_sw)  # measured 3.9x, 3.9x and 11x
    assert float(e_sw.min()) > 0.005


def test_mixed_batch_gradients_match_the_one_camera_path():
    geoms, _, srcs, dists = zip(*[_sample(c) for c in _cameras()[:2]], strict=True)
    src = torch.stack(srcs)
    T = torch.tensor(relative_pose(T_TGT, T_SRC), dtype=torch.float32)[None].repeat(2, 1, 1)
    D = torch.stack(dists).clone().requires_grad_(True)
    warp(src, D, T, BatchGeometry.select(list(geoms), [1, 0]), "depth")["image"].sum().backward()
    for b, k in enumerate((1, 0)):
        Db = torch.stack(dists)[b:b + 1].clone().requires_grad_(True)
        warp(src[b:b + 1], Db, T[b:b + 1], geoms[k], "depth")["image"].sum().backward()
        torch.testing.assert_close(D.grad[b], Db.grad[0], atol=1e-5, rtol=1e-4)


def test_one_calibration_batch_takes_the_one_camera_path(tmp_path):
    cams = [c.scaled(32, 24) for c in _cameras()]
    bank = TableBank.build(cams + [cams[0]], (32, 24), 2, tmp_path, "cpu")
    assert len(bank) == 4 and bank.geoms[3] is bank.geoms[0]  # the same lens shares one table
    g = bank.for_batch(torch.tensor([2, 2]))
    assert g[0] is bank.geoms[2][0] and g[1] is bank.geoms[2][1]
    mixed = bank.for_batch(torch.tensor([0, 2, 1]))
    assert isinstance(mixed[0], BatchGeometry) and mixed[1].size == (16, 12)
    assert mixed[0].ray_valid.shape == (3, 24, 32)
    assert [(g is bank.geoms[k][0], a, b) for (g, a, b), k in zip(mixed[0].runs, (0, 2, 1), strict=True)] == [
        (True, 0, 1), (True, 1, 2), (True, 2, 3)]
    runs = bank.for_batch(torch.tensor([1, 1, 0, 1]))[0].runs  # runs of consecutive samples
    assert [(a, b) for _, a, b in runs] == [(0, 2), (2, 3), (3, 4)]
    # three distinct tables, 2 scales: the rays channel-first (``rays`` (H, W, 3) is a view of them), the
    # rays over r_z, two masks, params
    px = 32 * 24 + 16 * 12
    assert bank.nbytes() == 3 * (px * (6 * 4 + 2)) + sum(4 * len(c.spec.params) * 2 for c in cams)
    g = bank.geoms[0][0]
    assert g.rays.data_ptr() == g.rays_cf.data_ptr() and torch.equal(g.rays, g.rays_cf.permute(1, 2, 0))


def test_mixed_batch_is_the_one_camera_path_per_sample_exactly():
    """Stacked once per batch and moved in one pass, every sample of a mixed batch (pinholes and a
    fisheye) gets bit for bit the image, validity, pixels, points and gradients the one-camera path
    gives it alone, for depth and distance; every warp of the batch shares the stacked tables."""
    geoms, tgts, srcs, dists = zip(*[_sample(c) for c in _cameras()], strict=True)
    src, D0 = torch.stack(srcs), torch.stack(dists)
    T0 = torch.tensor(relative_pose(T_TGT, T_SRC), dtype=torch.float32)[None].repeat(4, 1, 1)
    src, D0 = torch.cat([src, src[:1]]), torch.cat([D0, D0[2:3]])
    idx = [2, 0, 0, 1]
    for output in ("depth", "distance"):
        geom = BatchGeometry.select(list(geoms), idx)
        runs = []
        for _ in range(2):
            D, T = D0.clone().requires_grad_(True), T0.clone().requires_grad_(True)
            out = warp(src, D, T, geom, output, source_extra=D0)
            ((out["image"] * out["valid"]).sum() + out["points"].square().mean()).backward()
            runs.append({**out, "gD": D.grad, "gT": T.grad})
        stacked = dict(geom._stacked)
        assert set(stacked) == ({"rays_over_z_cf", "front"} if output == "depth" else {"rays_cf"})
        assert stacked["rays_over_z_cf" if output == "depth" else "rays_cf"].shape == (4, 3, 48, 64)
        for b, k in enumerate(idx):
            D, T = D0[b:b + 1].clone().requires_grad_(True), T0[b:b + 1].clone().requires_grad_(True)
            alone = warp(src[b:b + 1], D, T, geoms[k], output, source_extra=D0[b:b + 1])
            ((alone["image"] * alone["valid"]).sum() + alone["points"].square().mean() / 4).backward()
            for name in ("image", "valid", "uv", "points", "extra"):
                assert torch.equal(runs[0][name][b], alone[name][0]), (output, b, name)
            assert torch.equal(runs[0]["gD"][b], D.grad[0]) and torch.equal(runs[0]["gT"][b], T.grad[0])
        assert all(torch.equal(runs[0][n], runs[1][n]) for n in ("image", "gD", "gT"))
