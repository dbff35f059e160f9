"""Eval converts depth <-> distance with each frame's own rays, not the first training camera's."""

import numpy as np

from urdn_cli.cameras import create
from urdn_cli.evaluate.pipeline import convert_output, frame_ray_z


def _cam(f: float):
    return create("brown_conrady", width=160, height=80, fx=f, fy=f, cx=79.5, cy=39.5,
                  k1=-0.3, k2=0.1, p1=0.0, p2=0.0, k3=0.0)


def test_each_frame_gets_its_own_lens_rays_at_the_network_size():
    a, b = _cam(70.0), _cam(120.0)
    rz = frame_ray_z([a, b, a, None], (80, 40), fallback=b.scaled(80, 40))
    assert [r.shape for r in rz] == [(40, 80)] * 4
    # the wider lens (shorter focal length) has smaller z at the corner
    assert rz[0][0, 0] < rz[1][0, 0] < 1.0
    assert rz[0] is rz[2]  # one table per distinct lens
    np.testing.assert_array_equal(rz[3], rz[1])  # no camera of its own: the fallback's
    # the pixel (u, v) = (39, 19), next to the axis: its ray by hand from the scaled camera
    rays, _ = a.scaled(80, 40).unproject(np.array([[39.0, 19.0]]))
    assert abs(rz[0][19, 39] - rays[0, 2]) < 1e-6 and rz[0][19, 39] > 0.999


def test_crop_box_shifts_the_principal_point_before_scaling():
    a = _cam(70.0)
    (full,), (crop,) = frame_ray_z([a], (80, 40), None), frame_ray_z([a], (80, 40), None, boxes=[(40, 20, 80, 40)])
    # the crop's top-left pixel is the full image's pixel (40, 20): its ray is nearer the axis
    assert crop[0, 0] > full[0, 0]
    want = a.cropped(40, 20, 80, 40).scaled(80, 40)
    rays, _ = want.unproject(np.array([[0.0, 0.0]]))
    assert abs(crop[0, 0] - rays[0, 2]) < 1e-6


def test_distance_to_depth_uses_the_given_rays():
    rz = np.full((2, 3), 0.5, np.float32)
    out = convert_output(np.full((1, 2, 3), 10.0, np.float32), "distance", "depth", rz)
    np.testing.assert_allclose(out, 5.0)
