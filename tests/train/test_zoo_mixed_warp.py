"""A batch of a lens zoo's six families: each sample warped through its own model (another sample's
model raises its photometric error), and one output quantity (distance) for a run of several families."""

from __future__ import annotations

import numpy as np
import torch

from tests.analytic import Scene, relative_pose, render, yaw_pose
from urdn_cli.data.synthetic.lens_zoo import FAMILIES, draw_lenses
from urdn_cli.lut import get_or_bake
from urdn_cli.nets.output import run_output
from urdn_cli.train.table_bank import TableBank
from urdn_cli.train.view_synthesis import warp

SCENE = Scene(room=(6.0, 2.0, 12.0), freq=0.6, seed=3)
T_TGT = yaw_pose((0.3, 0.1, 0.0), 0.02)
T_SRC = yaw_pose((0.35, 0.05, 0.6), 0.06)


def _errors(out, tgt):
    """Mean photometric error of every sample over its valid pixels -> (B,)."""
    v = out["valid"][:, 0]
    err = (out["image"] - tgt).abs().mean(1)
    return torch.stack([err[b][v[b]].mean() for b in range(len(err))])


def test_a_mixed_family_batch_warps_each_sample_with_its_own_model(tmp_path):
    cams = [x.camera for x in draw_lenses(6, (64, 48), seed=2)]
    assert {c.model for c in cams} == set(FAMILIES)
    bank = TableBank.build(cams, (64, 48), 1, tmp_path, "cpu")
    tgts, srcs, dists = [], [], []
    for cam in cams:  # the scene through each lens, from the run's own table
        lut = get_or_bake(cam, (64, 48), scales=1, folder=tmp_path)
        rays, valid = lut.rays(0), lut.valid(0)
        tgt, dist, _ = render(SCENE, cam, T_TGT, rays, valid)
        src, _, _ = render(SCENE, cam, T_SRC, rays, valid)
        tgts.append(torch.from_numpy(tgt))
        srcs.append(torch.from_numpy(src))
        dists.append(torch.from_numpy(dist).float()[None])
    tgt, src, D = torch.stack(tgts), torch.stack(srcs), torch.stack(dists)
    T = torch.tensor(relative_pose(T_TGT, T_SRC), dtype=torch.float32)[None].repeat(6, 1, 1)
    own = warp(src, D, T, bank.for_batch(torch.arange(6))[0], "distance")
    e_own = _errors(own, tgt)
    assert float(e_own.max()) < 5e-3, e_own
    for b in range(6):  # the mixed batch gives each sample what its own camera alone gives it
        alone = warp(src[b:b + 1], D[b:b + 1], T[b:b + 1], bank.geoms[b][0], "distance")
        torch.testing.assert_close(own["image"][b], alone["image"][0], atol=1e-6, rtol=0)
    # two samples' camera models swapped (a 66° rectilinear and a 191° EUCM lens): both clearly worse,
    # the other four exactly as before
    i, j = ([c.model for c in cams].index(m) for m in ("rectilinear", "eucm"))
    calib = torch.arange(6)
    calib[i], calib[j] = j, i
    swapped = warp(src, D, T, bank.for_batch(calib)[0], "distance")
    e_sw = _errors(swapped, tgt)
    assert float(e_sw[i]) > 3 * float(e_own[i]) and float(e_sw[j]) > 3 * float(e_own[j]), (e_own, e_sw)  # 20x, 22x
    rest = [b for b in range(6) if b not in (i, j)]
    torch.testing.assert_close(e_sw[rest], e_own[rest], atol=1e-6, rtol=0)


def test_output_auto_is_distance_for_several_families_and_unchanged_for_one():
    assert run_output(["brown_conrady"] * 6) == "depth"  # six KITTI calibrations: as before
    assert run_output(["rectilinear"]) == "depth" and run_output(["kannala_brandt", "kannala_brandt"]) == "distance"
    assert run_output(["rectilinear", "brown_conrady"]) == "distance"
    assert run_output(list(FAMILIES)) == "distance"


def test_depth_for_a_depth_protocol_is_the_distance_times_the_tables_ray_z(tmp_path):
    """What ``urdn eval`` multiplies a distance network's output by where its protocol scores z-depth
    (``evaluate.pipeline.ray_z``) is the z of the run's own ray table, for every family."""
    from urdn_cli.evaluate.pipeline import convert_output, ray_z

    for lens in draw_lenses(6, (64, 48), seed=2):
        lut = get_or_bake(lens.camera, (64, 48), scales=1, folder=tmp_path)
        rays, valid = np.asarray(lut.rays(0)), np.asarray(lut.valid(0)).astype(bool)
        table_z = np.where(valid, rays[..., 2], 0.0)
        np.testing.assert_allclose(ray_z(lens.camera), table_z, atol=1e-6, rtol=0)
        depth = convert_output(np.full((1, 48, 64), 7.0, np.float32), "distance", "depth", ray_z(lens.camera))
        np.testing.assert_allclose(depth[0], 7.0 * table_z, atol=1e-5, rtol=0)
        if lens.hfov_deg > 180:  # past 90° off the axis the ray points backwards: negative z-depth
            assert float(table_z.min()) < 0
