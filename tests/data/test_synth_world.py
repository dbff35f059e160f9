"""The richer synthetic world (issue 26): moving cars, odometry noise, more test sequences. Each is off by
default, where the output stays as before; on, it changes exactly what it names."""

from __future__ import annotations

import json

import numpy as np
import pytest
from typer.testing import CliRunner

from urdn_cli.cli.main import app
from urdn_cli.data import kitti_files as KF
from urdn_cli.data.synthetic import trajectory, world
from urdn_cli.data.synthetic.writer import SynthOptions, split_sequences, synthesize

SMALL = dict(camera="kitti", size=(48, 16), sequences=1, frames=3, lidar_azimuth_step=6.0)
DRIVE = "2011_09_26/2011_09_26_drive_0001_sync"


def test_moving_cars_oncoming_and_one_keeping_its_distance():
    tr = trajectory.make(5)
    one = world.generate(5, -90, 300, dynamic=True, ego_lane_y=tr.y_lane)
    many = world.generate(5, -90, 300, dynamic=True, ego_lane_y=tr.y_lane, cars=4, lead_speed=tr.v0)
    static = world.generate(5, -90, 300, dynamic=False, ego_lane_y=tr.y_lane)
    moving = np.flatnonzero(np.abs(many.box_velocity).sum(1) > 0)
    assert len(moving) == 4 and len(np.flatnonzero(np.abs(one.box_velocity).sum(1) > 0)) == 1
    # one or two cars leave every standing primitive where it was (their draws come after, or apart)
    n = len(static.box_lo)
    np.testing.assert_array_equal(many.box_lo[:n], static.box_lo)
    np.testing.assert_array_equal(many.box_lo[: n + 1], one.box_lo)
    lead = moving[1]
    assert many.box_velocity[lead].tolist() == [tr.v0, 0.0, 0.0]
    centre_y = (many.box_lo[lead, 1] + many.box_hi[lead, 1]) / 2
    assert centre_y == pytest.approx(tr.y_lane)  # in the ego lane, 25 m ahead
    assert many.box_lo[lead, 0] == pytest.approx(25.0)
    for i in (moving[0], *moving[2:]):  # the others come towards the ego vehicle in the opposite lane
        assert many.box_velocity[i, 0] < -4.9
        assert (many.box_lo[i, 1] + many.box_hi[i, 1]) / 2 == pytest.approx(-tr.y_lane)
    # the lead car keeps its distance within the ego speed's swing (v0 ± a): never reached
    t = np.linspace(0, 3.0, 31)
    gap = many.box_lo[lead, 0] + tr.v0 * t - tr.x(t)
    assert gap.min() > 15.0


@pytest.mark.slow  # three small syntheses (~3 s)
def test_odometry_noise_changes_the_records_only(tmp_path):
    exact = synthesize(SynthOptions(out=tmp_path / "exact", **SMALL))
    noisy = synthesize(SynthOptions(out=tmp_path / "noisy", speed_noise=0.1, speed_bias=0.01, stamp_noise=0.001,
                                    **SMALL))
    synthesize(SynthOptions(out=tmp_path / "again", speed_noise=0.1, speed_bias=0.01, stamp_noise=0.001,
                                    **SMALL))
    assert noisy["speed_noise"] == 0.1 and exact["speed_noise"] == 0.0
    a, b, c = (tmp_path / k / DRIVE for k in ("exact", "noisy", "again"))
    # images are the same exposures; only what the odometry and the clocks record differs
    for rel in ("image_02/data/0000000001.png", "velodyne_points/data/0000000001.bin"):
        assert (a / rel).read_bytes() == (b / rel).read_bytes()
    va = np.stack([KF.read_oxts(p) for p in sorted((a / "oxts/data").glob("*.txt"))])
    vb = np.stack([KF.read_oxts(p) for p in sorted((b / "oxts/data").glob("*.txt"))])
    vf = KF.OXTS_FIELDS.index("vf")
    err = vb[..., vf] - va[..., vf]
    assert np.all(np.abs(err) > 0) and np.all(np.abs(err) < 0.1 * 5 + 0.01 * 20)
    pos = KF.OXTS_FIELDS.index("lat")
    np.testing.assert_array_equal(va[..., pos], vb[..., pos])  # the GPS position is as it was
    ta = KF.read_timestamps(a / "image_02/timestamps.txt")
    tb = KF.read_timestamps(b / "image_02/timestamps.txt")
    dt = (tb - ta) * 1e-9
    assert np.all(np.abs(dt) > 0) and np.all(np.abs(dt) < 0.006)
    # seeded: the same noise again
    for rel in ("oxts/data/0000000001.txt", "image_02/timestamps.txt"):
        assert (b / rel).read_bytes() == (c / rel).read_bytes()


def test_focal_spread_scales_the_later_dates_focal_lengths():
    from urdn_cli.data.synthetic import presets as P
    from urdn_cli.data.synthetic.writer import make_setup, perturbed_cameras

    cams = make_setup(SynthOptions(out=None, camera="kitti"), "kitti").kitti_cams
    fx = cams["02"]["K"][0]
    for spread in (0.03, 0.15):
        ratios = [perturbed_cameras(cams, np.random.default_rng(k), focal=spread)["02"]["K"][0] / fx
                  for k in range(200)]
        assert max(np.abs(np.array(ratios) - 1)) <= spread + 1e-6
        assert max(np.abs(np.array(ratios) - 1)) > 0.9 * spread  # the range is used, not a fraction of it
    assert P.kitti_raw_camera().params["fx"] > 0


def test_test_sequences_hold_out_whole_drives():
    assert split_sequences(8, 3) == {"train": [0, 1, 2, 3], "val": [4], "test": [5, 6, 7]}
    assert split_sequences(5) == {"train": [0, 1, 2], "val": [3], "test": [4]}  # the default 20 %
    from urdn_cli.errors import UserError

    with pytest.raises(UserError, match="--test-sequences must be 1..3"):
        split_sequences(5, 4)


@pytest.mark.parametrize("args, needle", [
    (["--dynamic", "--cars", "21"], "--cars must be 0..20, got 21"),
    (["--speed-noise", "nan"], "--speed-noise must be a finite number"),
    (["--speed-bias", "0.9"], "--speed-bias must be in [0, 0.5]"),
    (["--stamp-noise", "-0.001"], "--stamp-noise must be in [0, 0.02] s"),
    (["--sequences", "3", "--test-sequences", "2"], "--test-sequences must be 1..1 with 3 sequences"),
    (["--dates", "2", "--focal-spread", "0.5"], "--focal-spread must be in [0, 0.3], got 0.5"),
])
def test_bad_world_options_are_one_line(tmp_path, args, needle):
    r = CliRunner().invoke(app, ["synth", str(tmp_path / "out"), "--frames", "3", "--size", "48x16", *args])
    assert r.exit_code == 2, r.stderr
    assert r.stderr.strip().count("\n") == 0 and needle in r.stderr, r.stderr
    assert not (tmp_path / "out").exists()


@pytest.mark.slow  # one small synthesis (~1 s)
def test_cli_writes_the_test_sequences_and_says_what_moved(tmp_path):
    out = tmp_path / "d"
    r = CliRunner().invoke(app, ["synth", str(out), "--size", "48x16", "--sequences", "4", "--frames", "3",
                                 "--test-sequences", "2", "--dynamic", "--cars", "3", "--speed-noise", "0.1",
                                 "--lidar-step", "6", "--json"])
    assert r.exit_code == 0, r.stderr
    s = json.loads(r.stdout)
    assert s["cars"] == 3 and s["speed_noise"] == 0.1 and s["splits"]["test"] == 2 * 1
    drives = {ln.split()[0] for ln in (out / "splits/eigen/test_files.txt").read_text().splitlines()}
    assert drives == {"2011_09_26/2011_09_26_drive_0003_sync", "2011_09_26/2011_09_26_drive_0004_sync"}
