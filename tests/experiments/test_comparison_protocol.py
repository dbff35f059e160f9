"""The raw-vs-rectified comparison protocol (urdn_cli/evaluate/compare.py, groundtruth.shared_gt): its
floors agree between the two cameras on `urdn synth` data, where Monodepth2's defaults do not."""

from __future__ import annotations

import numpy as np
import pytest

from urdn_cli.cameras import create
from urdn_cli.evaluate import compare as C
from urdn_cli.evaluate import groundtruth as G

pytestmark = pytest.mark.slow  # the fixture synthesises raw and rectified datasets (~3 s)


@pytest.fixture(scope="module")
def kitti(tmp_path_factory):
    from urdn_cli.data.synthetic.writer import SynthOptions, synthesize

    root = tmp_path_factory.mktemp("cmp") / "kitti"
    synthesize(SynthOptions(out=root, camera="kitti", size=(384, 128), sequences=2, frames=5, seed=3,
                            lidar_azimuth_step=0.72))
    return root


def test_perfect_predictor_floors_agree_between_raw_and_rectified(kitti):
    cs = C.build(kitti)
    assert len(cs.lines) == 3
    floors = C.floors(cs)
    for view in C.VIEWS:
        raw, rect = floors[view]["raw"]["abs_rel"], floors[view]["rectified"]["abs_rel"]
        assert 0 < raw < 0.03 and 0 < rect < 0.03
        assert abs(raw - rect) < 0.005, (view, raw, rect)
    # the shared view scores the same LiDAR points in both cameras
    assert floors["shared"]["raw"]["n_pixels"] == floors["shared"]["rectified"]["n_pixels"] > 1000
    assert floors["shared"]["raw"]["n_pixels"] < floors["own"]["raw"]["n_pixels"]
    # Monodepth2's defaults (round(u) - 1, LiDAR x for rectified) give the gap the protocol removes
    md2 = C.build(kitti, rounding="kitti", rect_value="lidar_x")
    raw = C.score(md2.maps["own"]["raw"], C.perfect(md2.frames["raw"]), "own")["abs_rel"]
    rect = C.score(md2.maps["own"]["rectified"], C.perfect(md2.frames["rectified"]), "own")["abs_rel"]
    assert rect - raw > 0.005 and raw > floors["own"]["raw"]["abs_rel"] + 0.01


def _scan(n: int = 4000, seed: int = 0) -> np.ndarray:
    rng = np.random.default_rng(seed)
    # LiDAR frame: x forward, y left, z up
    return np.column_stack([rng.uniform(-5, 60, n), rng.uniform(-20, 20, n), rng.uniform(-2, 3, n),
                            np.zeros(n)]).astype(np.float32)


LIDAR_TO_CAM = np.array([[0, -1, 0, 0.1], [0, 0, -1, 0.05], [1, 0, 0, -0.2], [0, 0, 0, 1]], np.float64)


def test_rectified_depth_is_the_camera_z_of_the_projection():
    K = np.array([[200.0, 0, 191.5, -30.0], [0, 200.0, 63.5, 1.0], [0, 0, 1, 0.4]])
    P = K @ LIDAR_TO_CAM  # a translation in z as KITTI's P_rect_02 has
    velo = _scan()
    z = G.rectified_gt(velo, P, (128, 384), 0, "depth")
    x = G.rectified_gt(velo, P, (128, 384), 0, "lidar_x")
    assert np.all(x.value <= 60) and not np.allclose(x.value[: len(z.value)], z.value[: len(x.value)])
    # independent check: z of the camera-frame point, at the pixels where the maps agree on the point
    xyz = velo[:, :3].astype(np.float64) @ LIDAR_TO_CAM[:3, :3].T + LIDAR_TO_CAM[:3, 3]
    cam_z = xyz[:, 2] + 0.4
    uvw = np.c_[velo[:, :3], np.ones(len(velo))] @ P.T
    u, v = np.round(uvw[:, 0] / uvw[:, 2]), np.round(uvw[:, 1] / uvw[:, 2])
    ok = (velo[:, 0] >= 0) & (cam_z > 0) & (u >= 0) & (u < 384) & (v >= 0) & (v < 128)
    flat = (v[ok] * 384 + u[ok]).astype(np.int64)
    ref = {}
    for f, d in zip(flat, cam_z[ok], strict=True):
        ref[f] = min(ref.get(f, np.inf), d)
    assert sorted(ref) == z.index.tolist()
    assert np.allclose(z.value, [ref[f] for f in z.index.tolist()], rtol=1e-6)
    with pytest.raises(ValueError, match="value must be"):
        G.rectified_gt(velo, P, (128, 384), 0, "range")


def test_shared_points_of_identical_cameras_are_each_cameras_own():
    cam = create("rectilinear", 384, 128, fx=200.0, fy=200.0, cx=191.5, cy=63.5)
    K = np.array([[200.0, 0, 191.5, 0], [0, 200.0, 63.5, 0], [0, 0, 1, 0]])
    velo = _scan(seed=1)
    a, b = G.shared_gt(velo, LIDAR_TO_CAM, cam, K @ LIDAR_TO_CAM, (128, 384), 0, crop=None, max_depth=1e9)
    own = G.raw_gt(velo, LIDAR_TO_CAM, cam, "depth", 0)
    assert a.index.tolist() == b.index.tolist() == own.index.tolist()
    assert np.allclose(a.value, own.value) and np.allclose(b.value, own.value, rtol=1e-5)
    # inside both Garg crops and depth ranges only
    a, b = G.shared_gt(velo, LIDAR_TO_CAM, cam, K @ LIDAR_TO_CAM, (128, 384), 0, crop="garg", max_depth=30.0)
    assert 0 < len(a.index) == len(b.index) < len(own.index)
    assert a.value.max() < 30 and a.rows.min() >= int(0.40810811 * 128)


def test_shared_points_of_a_narrower_camera_are_a_subset():
    wide = create("rectilinear", 384, 128, fx=150.0, fy=150.0, cx=191.5, cy=63.5)
    K = np.array([[300.0, 0, 191.5, 0], [0, 300.0, 63.5, 0], [0, 0, 1, 0]])  # half the field of view
    velo = _scan(8000, seed=2)
    a, b = G.shared_gt(velo, LIDAR_TO_CAM, wide, K @ LIDAR_TO_CAM, (128, 384), 0)
    narrow = G.rectified_gt(velo, K @ LIDAR_TO_CAM, (128, 384), 0, "depth")
    assert len(a.index) == len(b.index) > 100
    assert set(b.index.tolist()) <= set(narrow.index.tolist())
    # the raw map's pixels are the wide camera's projections of the same points
    assert np.allclose(np.sort(a.value), np.sort(b.value), rtol=1e-5)
