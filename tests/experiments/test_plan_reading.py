"""experiments/plan.py: the cumulative ablation's run list, the pass's world, the run key and code stamp
(experiments/reading.py's readings: tests/experiments/test_reading.py)."""

from __future__ import annotations

import importlib.util
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]


def _load(name: str):
    spec = importlib.util.spec_from_file_location(name, ROOT / "experiments" / f"{name}.py")
    mod = importlib.util.module_from_spec(spec)
    sys.modules.setdefault(name, mod)
    spec.loader.exec_module(mod)
    return mod


@pytest.fixture(scope="module")
def P():
    return _load("plan")


BS, SR, CS = "ablation.backward_sequence=false", "ablation.super_resolution=false", "ablation.cross_sequence=false"


def test_table2_is_cumulative_as_in_the_paper(P):
    assert [name for name, _ in P.CUMULATIVE] == ["full", "−BS", "−BS −SR", "−BS −SR −CSDCL"]
    assert [sets for _, sets in P.CUMULATIVE] == [(), (BS,), (BS, SR), (BS, SR, CS)]
    assert P.cumulative_rows() == [("full", "raw"), ("−BS", "−BS"), ("−BS −SR", "−BS −SR"),
                                   ("−BS −SR −CSDCL", "−BS −SR −CSDCL")]
    # every ablation row trains at the raw row's size, with the terms removed so far and nothing else
    for name, sets in P.CUMULATIVE[1:]:
        table, data, row_sets, split = P.ROWS[name]
        assert (table, data, split) == ("table2", "kitti", "eigen")
        assert row_sets == (P.SIZE, *sets)
    assert P.ROWS["raw"][2] == (P.SIZE,) and P.ROWS["rectified"][2] == (P.SIZE, "data.raw=false")
    assert P.SIZE == "data.size=224x64"


def test_plan_trains_the_like_for_like_rows_first_three_seeds(P):
    runs = P.plan([2, 1, 0], 500)
    assert [(r.row, r.seed) for r in runs[:9]] == [("raw", 0), ("rectified", 0), ("raw", 1), ("rectified", 1),
                                                   ("raw", 2), ("rectified", 2), ("−BS", 0), ("−BS", 1), ("−BS", 2)]
    seeds = {}
    for r in runs:
        seeds.setdefault(r.row, []).append(r.seed)
    # three seeds for the headline rows, one for each learning curve, two for every other row
    assert {k: len(v) for k, v in seeds.items()} == {
        **{k: 2 for k in P.ROWS if P.ROWS[k][0] != "leave_one_out"}, "raw": 3, "rectified": 3, "−BS": 3,
        "curve raw": 1, "curve rectified": 1}
    assert len(runs) == 37 and not any(r.table == "leave_one_out" for r in runs)
    assert sum(r.table == "leave_one_out" for r in P.plan([0, 1], 500, leave_one_out=True)) == 6
    steps = {r.row: r.steps for r in runs}
    assert steps["−BS equal CPU"] == 637 and steps["curve raw"] == steps["curve rectified"] == 2000
    assert {v for k, v in steps.items() if k not in P.STEPS} == {500}
    one = next(r for r in runs if r.row == "one calibration")
    assert one.split == P.ONE_CALIBRATION_SPLIT and "data.split=one_calibration" in one.settings()
    # its 36 samples are 9 batches an epoch: the preset's 40 epochs would end it at 360 of six's 500 steps
    assert "optim.epochs=500" in one.settings() and one.epochs == 500
    near = next(r for r in runs if r.row == "fisheye native near start")
    assert {"model.init_depth=2.0", "loss.resolution=native"} <= set(near.settings()) and near.data == "fisheye"
    curve = next(r for r in runs if r.row == "curve rectified")
    assert {"optim.epochs=2000", "run.val_every_steps=50", "data.raw=false"} <= set(curve.settings())
    assert "run.seed=1" in runs[2].settings() and "optim.max_steps=500" in runs[2].settings()
    with pytest.raises(ValueError, match="unknown row"):
        P.plan([0], 10, ["raw", "nope"])
    with pytest.raises(ValueError, match="distinct"):
        P.plan([0, 0], 10)
    with pytest.raises(ValueError, match="at least 1"):
        P.plan([0], 0)


def test_the_pass_world_moves_and_its_odometry_is_noisy(P):
    specs = P.datasets()
    assert set(specs) == {"kitti", "kitti_w1", "fisheye", "many", "many_wide"}
    for spec in specs.values():
        o = spec.synth_options()
        assert o["dynamic"] and o["cars"] == 3 and o["speed_noise"] == 0.1 and o["speed_bias"] == 0.01
        assert o["stamp_noise"] == 0.001
    assert specs["kitti_w1"].seed == specs["kitti"].seed + 1 and specs["kitti"].test_sequences == 3
    assert specs["many_wide"].focal_spread == 0.15 and specs["many"].focal_spread == 0.03
    static = P.datasets(world=P.STATIC_WORLD)["kitti"].synth_options()
    assert not static["dynamic"] and static["speed_noise"] == 0.0


def test_run_key_is_the_resolved_config_and_dataset_not_the_paths(P):
    spec = P.datasets()["kitti"]
    cfg = {"data": {"root": "/a", "luts": "/a/luts", "raw": True}, "optim": {"max_steps": 500}}
    same = {"data": {"root": "/b", "luts": "/b/luts", "raw": True}, "optim": {"max_steps": 500}}
    other = {"data": {"root": "/a", "luts": "/a/luts", "raw": False}, "optim": {"max_steps": 500}}
    assert P.run_key(cfg, spec) == P.run_key(same, spec)
    assert P.run_key(cfg, spec) != P.run_key(other, spec)
    assert P.run_key(cfg, spec) != P.run_key(cfg, P.datasets(data_seed=1)["kitti"])
    run = P.plan([0], 5, ["−BS −SR"])[0]
    assert P.run_folder(Path("/o"), run, "k").as_posix() == "/o/train/BS__SR-s0-k"


def test_code_stamp_follows_training_sources_only(P, tmp_path):
    pkg = tmp_path / "urdn_cli"
    for rel in ("__init__.py", "train/loss.py", "evaluate/report.py", "cli/main.py"):
        (pkg / rel).parent.mkdir(parents=True, exist_ok=True)
        (pkg / rel).write_text("x = 1\n")
    s0 = P.code_stamp(tmp_path)
    (pkg / "evaluate/report.py").write_text("x = 2\n")
    (pkg / "cli/main.py").write_text("x = 2\n")
    assert P.code_stamp(tmp_path) == s0
    (pkg / "train/loss.py").write_text("x = 2\n")
    assert P.code_stamp(tmp_path) != s0
    assert P.repo_root(pkg / "train") == tmp_path
