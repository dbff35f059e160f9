"""Camera maps from a ray table against the lens model's own unprojection, and their batching."""

from __future__ import annotations

import math

import numpy as np
import pytest
import torch

from tests.cameras.cases import CASES
from urdn_cli.cameras import create
from urdn_cli.lut import bake
from urdn_cli.nets.camera_maps import CHANNELS, batch_maps, maps_from_rays, table_maps, tile

# (case, table size): every lens family of issue 29, each at a small size of its own aspect
LENSES = {
    "brown_conrady_kitti02": (96, 32),
    "polynomial_woodscape_fv": (64, 48),  # the 190° fisheye
    "double_sphere_euroc": (64, 40),
    "kannala_brandt_190": (64, 48),
    "eucm_euroc": (64, 40),
    "rectilinear_kitti_rect": (96, 32),
}


def reference_maps(camera, width: int, height: int) -> np.ndarray:
    """(5, H, W) float64 from ``Camera.unproject`` of the pixel centres of ``camera`` scaled to the
    size, computed here channel by channel (x, y, z, arccos(z)/π, valid; 0 where invalid)."""
    cam = camera if (camera.width, camera.height) == (width, height) else camera.scaled(width, height)
    u, v = np.meshgrid(np.arange(width, dtype=np.float64), np.arange(height, dtype=np.float64))
    rays, valid = cam.unproject(np.stack([u, v], -1))
    rays, valid = np.asarray(rays, np.float64), np.asarray(valid, bool)
    out = np.zeros((5, height, width))
    for c in range(3):
        out[c][valid] = rays[..., c][valid]
    out[3][valid] = np.arccos(np.clip(rays[..., 2][valid], -1, 1)) / math.pi
    out[4][valid] = 1.0
    return out


@pytest.mark.parametrize("case", sorted(LENSES))
def test_table_maps_equal_the_unprojection_of_every_scale(case):
    model, w0, h0, params = CASES[case]
    cam = create(model, w0, h0, name=case, **params)
    W, H = LENSES[case]
    table = bake(cam, (W, H), scales=3)
    maps = table_maps(table, 3)
    assert len(maps) == 3
    for s, m in enumerate(maps):
        assert m.dtype == torch.float32 and tuple(m.shape) == (len(CHANNELS), H >> s, W >> s)
        ref = reference_maps(table.camera, W >> s, H >> s)  # the training camera at scale s's own size
        assert (m[4].numpy() == ref[4]).all(), f"scale {s}: valid masks differ"
        np.testing.assert_allclose(m.numpy(), ref, rtol=0, atol=1e-6, err_msg=f"{case} scale {s}")
        # the rays are unit where valid, so ray_z and theta agree
        ok = ref[4] > 0
        np.testing.assert_allclose(np.cos(math.pi * m[3].numpy()[ok]), m[2].numpy()[ok], atol=1e-5)
    if model in ("polynomial", "kannala_brandt"):  # the 190° fisheyes see past 90°: theta above one half
        assert float(maps[0][3].max()) > 0.5
    if model == "kannala_brandt":  # its corners are outside the lens's domain: every channel 0 there
        bad = maps[0][4] == 0
        assert 0 < int(bad.sum()) < bad.numel() // 10
        assert float(maps[0][:, bad].abs().max()) == 0.0


def test_maps_of_known_rays_and_zero_where_invalid():
    s = math.sqrt(0.5)
    rays = torch.tensor([[[0.0, 0.0, 1.0], [1.0, 0.0, 0.0], [0.0, s, s], [0.0, 0.0, -1.0], [0.6, 0.0, 0.8]]])
    valid = torch.tensor([[True, True, True, True, False]])
    m = maps_from_rays(rays, valid)
    assert tuple(m.shape) == (5, 1, 5)
    expect = torch.tensor([
        [0.0, 1.0, 0.0, 0.0, 0.0],  # ray_x
        [0.0, 0.0, s, 0.0, 0.0],  # ray_y
        [1.0, 0.0, s, -1.0, 0.0],  # ray_z
        [0.0, 0.5, 0.25, 1.0, 0.0],  # theta / pi: 0°, 90°, 45°, 180°; invalid -> 0
        [1.0, 1.0, 1.0, 1.0, 0.0],  # valid
    ])
    assert float((m[:, 0] - expect).abs().max()) < 1e-7
    # a batch of tables ``(B, H, W, 3)`` -> ``(B, C, H, W)``
    assert tuple(maps_from_rays(rays.expand(2, -1, -1, -1), valid.expand(2, -1, -1)).shape) == (2, 5, 1, 5)
    with pytest.raises(ValueError, match="rays must be"):
        maps_from_rays(rays[..., :2], valid)


def test_batch_maps_pick_each_samples_camera_and_tile_serves_stacked_batches():
    a = [torch.full((5, 4, 6), 1.0), torch.full((5, 2, 3), 1.0)]
    b = [torch.full((5, 4, 6), 2.0), torch.full((5, 2, 3), 2.0)]
    out = batch_maps([a, b], torch.tensor([1, 0, 1]))
    assert [tuple(m.shape) for m in out] == [(3, 5, 4, 6), (3, 5, 2, 3)]
    assert out[0][:, 0, 0, 0].tolist() == [2.0, 1.0, 2.0] and out[1][:, 0, 0, 0].tolist() == [2.0, 1.0, 2.0]
    # frame-major stacking (k·B) repeats the B samples' maps k times; one camera's map expands
    assert tile(out[0], 6)[:, 0, 0, 0].tolist() == [2.0, 1.0, 2.0, 2.0, 1.0, 2.0]
    assert tuple(tile(a[0].unsqueeze(0), 4).shape) == (4, 5, 4, 6)
    with pytest.raises(ValueError, match="cannot serve a batch of 4"):
        tile(out[0], 4)
