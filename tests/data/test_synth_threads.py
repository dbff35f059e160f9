"""The renderer's output for a seed does not depend on how many cores render it (``synthetic/parallel.py``)."""

from __future__ import annotations

import hashlib

import numpy as np
import pytest
import torch

from urdn_cli.data.synthetic import lidar, parallel, raycast
from urdn_cli.data.synthetic import presets as P
from urdn_cli.data.synthetic import trajectory as TR
from urdn_cli.data.synthetic import world as Wd
from urdn_cli.data.synthetic.render import CameraRenderer
from urdn_cli.data.synthetic.writer import SynthOptions, synthesize


@pytest.fixture(scope="module")
def street():
    return TR.make(4), Wd.generate(4, -90.0, 200.0, dynamic=True)


@pytest.mark.parametrize("rig, size", [(P.kitti_rigs()[0], (160, 60)), (P.woodscape_rig(), (128, 96))],
                         ids=["kitti_raw", "woodscape_fv"])
def test_frame_is_identical_at_1_2_and_3_threads(street, rig, size):
    traj, world = street
    r = CameraRenderer(rig.camera.scaled(*size), rig.T_vehicle_from_cam)
    frames = {}
    for n in (1, 2, 3):
        r.threads = n
        frames[n] = r.render(world, 1.3, traj.T_world_from_vehicle(1.3))
    for n in (2, 3):
        for key in ("rgb", "depth", "distance"):
            assert np.array_equal(getattr(frames[1], key), getattr(frames[n], key)), (n, key)
    f = frames[1]
    assert f.rgb.shape == (size[1], size[0], 3) and (f.depth > 0).mean() > 0.5  # a real street was drawn


def test_lidar_sweep_is_identical_at_1_and_2_threads(street):
    traj, world = street
    T = traj.T_world_from_vehicle(0.7) @ P.kitti_rigs()[0].T_vehicle_from_lidar
    a = lidar.scan(world, 0.7, T, azimuth_step_deg=1.0, threads=1)
    b = lidar.scan(world, 0.7, T, azimuth_step_deg=1.0, threads=2)
    assert a.shape == b.shape and a.shape[0] > 1000 and np.array_equal(a, b)


def test_parts_are_a_partition_and_the_torch_thread_count_is_restored():
    parts = parallel.strided_parts(10, 3)
    assert [p.tolist() for p in parts] == [[0, 3, 6, 9], [1, 4, 7], [2, 5, 8]]
    assert [p.tolist() for p in parallel.strided_parts(2, 5)] == [[0], [1]]
    before = torch.get_num_threads()
    with parallel.torch_threads(1):
        assert torch.get_num_threads() == 1
        assert parallel.run_parts(lambda p: int(p.sum()), parts, 2) == [18, 12, 15]
    assert torch.get_num_threads() == before


def test_packet_bound_never_exceeds_a_real_hit():
    """The culling bound (packet–box interval test) is below every ray's exact hit in the box, and inf
    only for packets that miss it: checked against the per-ray slab test on random packets."""
    g = np.random.default_rng(0)
    culled = tight = 0
    for _ in range(200):
        axis = g.normal(size=3)
        axis /= np.linalg.norm(axis)
        d = axis + 0.05 * g.normal(size=(16, 3))
        d /= np.linalg.norm(d, axis=1, keepdims=True)
        size = g.uniform(0.1, 10, 3)
        lo = axis * g.uniform(3, 60) + g.uniform(-4, 4, 3) - size / 2  # about where the packet points
        hi = lo + size
        inv = 1 / d
        t1, t2 = (lo * inv), (hi * inv)
        tn, tx = np.minimum(t1, t2).max(1), np.maximum(t1, t2).min(1)
        hit = (tn <= tx) & (tn > raycast.EPS_T)
        dt = torch.as_tensor(d)
        bound = float(raycast.packet_box_near(dt.min(0).values[None], dt.max(0).values[None],
                                              torch.as_tensor(lo)[None], torch.as_tensor(hi)[None])[0])
        if hit.any():
            assert bound <= tn[hit].min()
            tight += bound > 0.5 * tn[hit].min()
        assert bound >= 0
        culled += bound == np.inf
    assert 20 < culled < 180 and tight > 20  # it does cull, and its bound is close to the hits


def _digest(root) -> dict[str, str]:
    return {str(p.relative_to(root)): hashlib.sha256(p.read_bytes()).hexdigest()
            for p in sorted(root.rglob("*")) if p.is_file()}


@pytest.mark.slow  # three syntheses per camera (~1-1.5 s)
@pytest.mark.parametrize("camera, size", [("kitti", (96, 36)), ("woodscape_fv", (64, 48))])
def test_synth_writes_the_same_bytes_at_1_2_and_3_threads(tmp_path, camera, size):
    """Frames render side by side (``parallel.ahead``): 3 threads on 3-frame sequences leaves some idle."""
    sums = {}
    for n in (1, 2, 3):
        out = tmp_path / f"t{n}"
        synthesize(SynthOptions(out=out, camera=camera, size=size, sequences=1, frames=3, seed=2,
                                lidar_azimuth_step=2.0, threads=n))
        sums[n] = _digest(out)
    assert len(sums[1]) > 20 and sums[1] == sums[2] == sums[3]


def test_ahead_keeps_the_order_and_stops_cleanly():
    import time

    def slow(x: int) -> int:
        time.sleep(0.002 * (x % 3))
        return x * x

    assert list(parallel.ahead(slow, range(12), threads=3)) == [x * x for x in range(12)]
    assert list(parallel.ahead(slow, [], threads=2)) == []
    it = parallel.ahead(slow, range(100), threads=2)
    assert [next(it), next(it)] == [0, 1]
    it.close()  # the consumer stops early: what was queued is cancelled, nothing hangs
