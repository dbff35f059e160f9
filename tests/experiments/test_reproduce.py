"""experiments/reproduce.py: seeds, the one-calibration split, the run-reuse checks, and docs/results.md
rendered from a fabricated results.json (every number in it comes from there)."""

from __future__ import annotations

import importlib.util
import json
import sys
from pathlib import Path

import pytest

from tests.disk import NARROW

ROOT = Path(__file__).resolve().parents[2]


@pytest.fixture(scope="module")
def rep():
    sys.path.insert(0, str(ROOT / "experiments"))
    spec = importlib.util.spec_from_file_location("reproduce", ROOT / "experiments" / "reproduce.py")
    mod = importlib.util.module_from_spec(spec)
    sys.modules["reproduce"] = mod  # the pool's processes find its jobs by this name
    spec.loader.exec_module(mod)
    return mod


def test_parse_seeds(rep):
    assert rep.parse_seeds("2, 0,1") == [0, 1, 2]
    with pytest.raises(ValueError, match="--seeds"):
        rep.parse_seeds("0,one")
    with pytest.raises(ValueError, match="no seed"):
        rep.parse_seeds(" , ")
    with pytest.raises(ValueError, match="a seed is repeated"):
        rep.parse_seeds("0,0")
    with pytest.raises(ValueError, match="non-negative"):
        rep.parse_seeds("-1,2")


def test_six_equal_lines_spread_the_one_calibration_count_over_every_calibration(rep):
    lines = [f"2011_09_{d}/2011_09_{d}_drive_0001_sync {f:010d} {side}" for d in ("26", "28", "29")
             for side in "lr" for f in range(1, 19)]
    got = rep.six_equal_lines(lines, 36)
    assert len(got) == 36 and len(set(got)) == 36
    per = {}
    for ln in got:
        date, _, side = ln.split()
        per.setdefault((date.split("/")[0], side), []).append(ln)
    assert sorted(len(v) for v in per.values()) == [6] * 6
    # evenly spaced through each calibration's frames: the first and the last frame are among them
    assert [ln.split()[1] for ln in per[("2011_09_26", "l")]][::5] == ["0000000001", "0000000018"]
    assert len(rep.six_equal_lines(lines, 40)) == 40 and rep.six_equal_lines([], 5) == []


@pytest.mark.parametrize("argv, needle", [
    (["--seeds", "0,0"], "error: --seeds 0,0: a seed is repeated"),
    (["--steps", "-5"], "error: --steps: the step count must be at least 1, got -5"),
    (["--rows", "raw,nope"], "error: --rows: unknown row(s) nope; the rows are raw, rectified"),
    (["--sequences", "2"], "error: --sequences 2, --test-sequences 3"),
])
def test_bad_input_is_one_line_exit_2_and_nothing_written(rep, tmp_path, capsys, argv, needle):
    assert rep.main([*argv, "--no-train", "--out", str(tmp_path / "o"), "--docs", str(tmp_path / "d")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith(needle), err
    assert not (tmp_path / "o").exists() and not (tmp_path / "d").exists()


def test_a_results_folder_of_other_code_is_refused_without_training(rep, tmp_path, capsys):
    out = tmp_path / "o"
    args = ["--rows", "raw", "--seeds", "0", "--out", str(out), "--docs", str(tmp_path / "d"), "--no-train"]
    specs = rep.P.datasets()
    job = rep.jobs_for(rep.P.plan([0], 500, ["raw"]), specs, out.resolve(), 1)[0]
    _done(Path(job["folder"]), job["key"], "0" * 16)
    before = sorted(p.relative_to(out) for p in out.rglob("*"))
    assert rep.main(args) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "were trained by code 0000000000000000, this checkout is" in err[0], err
    assert sorted(p.relative_to(out) for p in out.rglob("*")) == before and not (tmp_path / "d").exists()


def test_one_calibration_lines(rep):
    lines = ["2011_09_28/2011_09_28_drive_0001_sync 0000000003 l", "2011_09_26/2011_09_26_drive_0001_sync 0000000001 l",
             "2011_09_26/2011_09_26_drive_0001_sync 0000000001 r", "2011_09_26/2011_09_26_drive_0002_sync 0000000004 l",
             ""]
    assert rep.one_calibration_lines(lines) == ["2011_09_26/2011_09_26_drive_0001_sync 0000000001 l",
                                                "2011_09_26/2011_09_26_drive_0002_sync 0000000004 l"]
    assert rep.one_calibration_lines([]) == []


def _done(folder: Path, key: str, stamp: str, **extra) -> None:
    folder.mkdir(parents=True)
    (folder / "done.json").write_text(json.dumps({"key": key, "code_stamp": stamp, **extra}))


def test_finished_runs_are_reused_only_with_their_key_and_a_known_code_stamp(rep, tmp_path):
    _done(tmp_path / "a", "k1", "s1")
    assert rep.finished(tmp_path / "a", "k1", "s1")["key"] == "k1"
    assert rep.finished(tmp_path / "a", "k2", "s1") is None  # another config
    assert rep.finished(tmp_path / "a", "k1", "s2") is None  # other code
    assert rep.stale(tmp_path / "a", "k1", "s2") and not rep.stale(tmp_path / "a", "k1", "s1")
    assert not rep.stale(tmp_path / "a", "k2", "s2") and not rep.stale(tmp_path / "none", "k1", "s1")
    _done(tmp_path / "b", "k1", "s1", verified_stamps=["s3"])
    assert rep.finished(tmp_path / "b", "k1", {"s3", "s9"}) is not None
    # an adopted run (another key, compatible config) answers to the keys it was verified under
    _done(tmp_path / "c", "k1", "s1", verified_keys=["k2"], verified_stamps=["s2"])
    assert rep.finished(tmp_path / "c", "k2", "s2") is not None and rep.finished(tmp_path / "c", "k3", "s2") is None
    assert rep.stale(tmp_path / "c", "k3", "s2", adopted=True) and not rep.stale(tmp_path / "c", "k3", "s2")


def test_step_losses_and_same_steps(rep, tmp_path):
    recs = [{"step": 1, "lr": 1e-4, "photo": 0.3, "photo_bwd": 0.4, "smooth": 0.2, "consist": 1.9, "loss": 0.79,
             "img_per_s": 3.0},
            {"step": 2, "lr": 2e-4, "photo": 0.29, "photo_bwd": 0.4, "smooth": 0.2, "consist": 1.9, "loss": 0.78,
             "img_per_s": 9.0},
            {"step": 2, "val": {"metrics": {}}}, {"step": 3, "loss": 0.7}]
    f = tmp_path / "metrics.jsonl"
    f.write_text("\n".join(json.dumps(r) for r in recs) + "\n")
    got = rep.step_losses(f, 2)
    assert [r["step"] for r in got] == [1, 2] and "img_per_s" not in got[0] and got[1]["loss"] == 0.78
    other = [dict(r) for r in got]
    assert rep.same_steps(got, other)
    other[1]["photo"] = 0.29000001
    assert not rep.same_steps(got, other)
    assert not rep.same_steps(got, got[:1])


def _m(abs_rel: float) -> dict:
    return {"abs_rel": abs_rel, "sq_rel": 2.0, "rmse": 6.0, "rmse_log": 0.35, "a1": 0.7, "a2": 0.85, "a3": 0.9}


SEQ = ["d1"] * 4 + ["d2"] * 4 + ["d3"] * 4  # a world's 12 test frames in 3 drives
BASE = [0.30, 0.32, 0.34, 0.36] * 3


def _view(shift: float) -> dict:
    """A comparison-protocol view of one run: every frame at BASE + shift."""
    v = [b + shift for b in BASE]
    return {**_m(sum(v) / len(v)), "n_pixels": 100, "per_frame": {"abs_rel": v}}


def _row(own: dict, shared: dict | None = None, world: str = "kitti") -> dict:
    """``own``/``shared``: seed -> shift of every frame."""
    return {s: {"world": world, "own": _view(x), **({"shared": _view(shared[s])} if shared else {})}
            for s, x in own.items()}


def _world(n_frames: int = 12) -> dict:
    const = {"value_m": 10.0, "abs_rel": 0.5, "a1": 0.1, "per_frame": [0.5] * n_frames}
    return {"n_test_frames": n_frames, "sequences": SEQ,
            "floors": {v: {c: {**_m(0.015), "n_pixels": 100} for c in ("raw", "rectified")} for v in ("own", "shared")},
            "constants": {v: {c: const for c in ("raw", "rectified")} for v in ("own", "shared")},
            "points": {"raw": 117943, "rectified": 103931}, "sizes": {"raw": [384, 128], "rectified": [343, 94]},
            "train_frames": 84}


def _fish(level: float) -> dict:
    return {"lidar": _m(level), "per_frame": {"abs_rel": [level] * 12, "constant_abs_rel": [0.5] * 12,
                                              "sequence": SEQ}}


def _results() -> dict:
    # raw lower than rectified by exactly 0.1 on every frame of both seeds (own view): the interval is
    # [−0.1, −0.1]; shared view: raw higher by 0.05 everywhere; −BS worse than full by 0.05; −BS −SR against
    # −BS: +0.02 with seed 0, −0.02 with seed 1 — the seed stage draws a mean of +0.02, 0, −0.02 (1/4, 1/2,
    # 1/4): interval [−0.02, +0.02]
    t1 = {"raw": _row({"0": -0.1, "1": -0.1}, {"0": 0.05, "1": 0.05}),
          "rectified": _row({"0": 0.0, "1": 0.0}, {"0": 0.0, "1": 0.0})}
    t2 = {"−BS": _row({"0": -0.05, "1": -0.05}), "−BS −SR": _row({"0": -0.03, "1": -0.07}),
          "−BS equal CPU": _row({"0": -0.15, "1": -0.15})}
    world = _world()
    runs = [{"row": "raw", "seed": 0, "world": "kitti", "key": "abc", "steps": 500, "cpu_seconds": 1500.0,
             "wall_seconds": 3000.0, "skipped_steps": 0, "code_stamp": "c0de"}]
    return {"pass": {"steps": 500, "seeds": [0, 1], "data_seed": 0, "sequences": 5, "frames": 30, "jobs": 2,
                     "threads": 1, "code_stamp": "st", "runs_finished": 1, "runs_total": 18,
                     "cpu_seconds_train": 7200.0, "cpu_seconds_eval": 60.0},
            "runs": runs, "worlds": {"kitti": world}, "table1": t1, "table2": t2, "floors": world["floors"],
            "floors_monodepth2_defaults": {"raw": _m(0.045), "rectified": _m(0.062)}, "n_test_frames": 12,
            "fisheye": {"fisheye": {"0": _fish(0.6), "1": _fish(0.6)}}, "many": {}, "fov_cropped": [["cam", 0.15]]}


def test_render_reads_every_row_from_the_statistics(rep):
    md = rep.render(_results())
    assert "--steps 500 --seeds 0,1 --seed 0`" in md
    assert "CPU time of the pass: 2.00 h for its 1 runs" in md and "plus 1.0 min for evaluating" in md
    assert "worlds: kitti 12 test frames in 3 sequences" in md
    # table 1: own view raw − rectified exactly −0.1 on every frame: [−0.1, −0.1], not worse (margin 0.01)
    assert "| own | 0.015 | 0.015 | 0.500 / 0.500 | 0.230; 0.230 / 0.230 | 0.330; 0.330 / 0.330 | -0.100 [-0.100, " \
           "-0.100] | reproduces |" in md
    assert "| shared | 0.015 | 0.015 | 0.500 / 0.500 | 0.380; 0.380 / 0.380 | 0.330; 0.330 / 0.330 | +0.050 " \
           "[+0.050, +0.050] | contradicts |" in md
    assert "- Table 1, own view, raw − rectified abs rel: raw is not worse than rectified (margin 0.010): -0.100 " \
           "(95 % interval -0.100 to -0.100, p < 0.001; 2 of 2 seeds agree in sign; 12 test frames in 3 sequences)" \
           in md
    assert "  - Raw is also lower outright" in md
    assert "  - Not like for like: the raw view holds +13% field of view (117,943 against 103,931 LiDAR points); the " \
           "frames are resized by different factors (raw ×0.58/×0.50, rectified ×0.65/×0.68); 500 steps on 84 " \
           "training frames" in md
    assert "- Table 1, shared view, raw − rectified abs rel: raw is worse than rectified (margin 0.010)" in md
    assert "the floors are 0.045 raw and 0.062 rectified" in md and "+0.017 abs rel" in md
    # learning: each row against the best constant, frame by frame
    assert "- Learning, raw (own view, test frames) against the best constant depth, abs rel difference: -0.270 " \
           "(95 % interval -0.270 to -0.270" in md and "— learned (the constant 0.500, the row 0.230)." in md
    # table 2, cumulative: each row against the row above; a row outside the chain against full
    assert "| −BS | 0.280 | 0.280 / 0.280 | full | +0.050 [+0.050, +0.050] | 2 of 2 | reproduces |" in md
    assert "| −BS −SR | 0.280 | 0.300 / 0.260 | −BS | +0.000 [-0.020, +0.020] | 0 of 2 | not distinguishable |" in md
    assert "| −BS −SR −CSDCL | not run |" in md
    assert "| −BS equal CPU | 0.180 | 0.180 / 0.180 | full | -0.050 [-0.050, -0.050] | 2 of 2 | contradicts |" in md
    assert "**−BS equal CPU** removes the backward sequence and trains 637 steps (1.274× the pass's" in md
    assert "- −BS −SR against −BS, abs rel difference: +0.000 (95 % interval -0.020 to +0.020, p = 1.000; 0 of 2 " \
           "seeds agree in sign; 12 test frames in 3 sequences) — the interval contains zero: not distinguishable" in md
    # the fisheye as measured: worse than its constant on every frame
    assert "| 190° fisheye, full-resolution loss (the paper's) | 0.600; 0.600 / 0.600 | 0.500 | +0.100 [+0.100, " \
           "+0.100] | worse than the constant |" in md
    assert "  - Not below the constant on its own: seed 0 (0.600 against 0.500), seed 1 (0.600 against 0.500)" in md
    assert "each scale's loss at its own size −" not in md  # one fisheye row: nothing to compare
    assert "| raw | 0 | kitti | 500 | 1500 | 3000 | 0 | `abc` | `c0de` |" in md
    assert "Not every run trained" not in md
    res = _results()
    res["fisheye"]["fisheye native"] = {"0": _fish(0.3), "1": _fish(0.3)}
    md = rep.render(res)
    assert "- LiDAR abs rel, from the default start, each scale's loss at its own size − the full-resolution loss: " \
           "-0.300 (95 % interval -0.300 to -0.300" in md and "reproduces (not worse by more than 0.010)" in md
    assert "from the near-field start" not in md
    res["fisheye"]["fisheye near start"] = {"0": _fish(0.35), "1": _fish(0.35)}
    res["fisheye"]["fisheye native near start"] = {"0": _fish(0.36), "1": _fish(0.36)}
    md = rep.render(res)
    assert "| 190° fisheye, full-resolution loss, near-field start | 0.350; 0.350 / 0.350 | 0.500 | -0.150" in md
    assert "- LiDAR abs rel, from the near-field start, each scale's loss at its own size − the full-resolution " \
           "loss: +0.010 (95 % interval +0.010 to +0.010" in md
    res = _results()
    res["runs"][0]["steps"] = 360
    assert "**Not every run trained the pass's 500 steps:** raw seed 0 (360)." in rep.render(res)


def test_render_pools_the_second_world(rep):
    # raw w1 / rectified w1 in kitti_w1 join Table 1's pairs as a second group (seeds resampled within it)
    res = _results()
    res["worlds"]["kitti_w1"] = _world()
    res["table1"]["raw w1"] = _row({"0": -0.2}, {"0": 0.05}, world="kitti_w1")
    res["table1"]["rectified w1"] = _row({"0": 0.0}, {"0": 0.0}, world="kitti_w1")
    md = rep.render(res)
    # (−0.1 − 0.1 − 0.2) / 3 on every draw: each world's replicates are fixed under its own resampling
    assert "| own | 0.015 | 0.015 | 0.500 / 0.500 | 0.197; 0.230 / 0.230 / 0.130 | 0.330; 0.330 / 0.330 / 0.330 | " \
           "-0.133 [-0.133, -0.133] | reproduces |" in md
    assert "3 of 3 seeds agree in sign; 24 test frames in 6 sequences, 2 worlds)" in md


def test_render_deployment_and_curves(rep):
    res = _results()
    # raw: +0.03 on every frame at ±5 %, rectified +0.04: the gap +0.01 exactly
    res["deployment"] = [{"focal": f, "n": 12, "raw": _m(0.3), "rectified": _m(0.35), "raw_seeds": [0.3, 0.3],
                          "rectified_seeds": [0.35, 0.35], "sequences": SEQ,
                          "raw_frames": [[0.3 + 0.6 * abs(f)] * 12] * 2,
                          "rectified_frames": [[0.35 + 0.8 * abs(f)] * 12] * 2} for f in rep.PERTURB]
    res["deployment_seeds"] = [0, 1]
    res["curves"] = {"curve raw": {"0": [{"step": 50, "abs_rel": 0.4, "best_constant_abs_rel": 0.5},
                                         {"step": 100, "abs_rel": 0.35, "best_constant_abs_rel": 0.5}]}}
    md = rep.render(res)
    assert "| -5% | 0.300 | 0.350 | +0.030 [+0.030, +0.030] | +0.040 [+0.040, +0.040] | +0.010 [+0.010, +0.010] |" \
        in md
    assert "| +0% | 0.300 | 0.350 | | | |" in md
    assert "- Focal -5%: raw changes by +0.030 (95 % interval +0.030 to +0.030" in md
    assert "rectified's change − raw's: +0.010 (95 % interval +0.010 to +0.010) — the rectify-by-nominal pipeline's " \
           "change is the larger." in md
    assert "| step | curve raw, seed 0 | best constant |" in md and "| 100 | 0.350 | 0.500 |" in md


def test_plots_write_a_png(rep, tmp_path):
    res = _results()
    res["deployment"] = [{"focal": f, "raw": _m(0.3), "rectified": _m(0.35), "raw_seeds": [0.29, 0.31],
                          "rectified_seeds": [0.34, 0.36]} for f in rep.PERTURB]
    names = rep.plots(tmp_path, res)
    assert all((tmp_path / n).stat().st_size > 5000 for n in names)


def test_render_many_calibrations_scores_each_run_on_its_own_frames(rep):
    cals = ["2011_09_28/image_03", "2011_09_26/image_03", "2011_09_26/image_02"]

    def ev(vals: dict, world: str = "many") -> dict:
        pf = {"abs_rel": [v for v in vals.values() for _ in range(4)], "calibration": [c for c in vals for _ in
                                                                                        range(4)],
              "sequence": [f"{c}/drive4" for c in vals for _ in range(4)],
              "calibration_constant_abs_rel": [0.3] * 4 * len(vals)}
        return {"world": world, "all": _m(sum(vals.values()) / len(vals)), "best_constant": {"abs_rel": 0.44},
                "by_calibration": {k: {"n_images": 4, "metrics": _m(v), "best_constant": {"abs_rel": 0.3}}
                                   for k, v in vals.items()}, "per_frame": pf}
    res = _results()
    res["many"] = {"six calibrations": {"0": ev(dict.fromkeys(cals, 0.40)), "1": ev(dict.fromkeys(cals, 0.42))},
                   "one calibration": {"0": ev(dict(zip(cals, (0.9, 0.8, 0.30), strict=True))),
                                       "1": ev(dict(zip(cals, (0.9, 0.8, 0.31), strict=True)))},
                   "six wide": {"0": ev(dict.fromkeys(cals, 0.305), "many_wide"),
                                "1": ev(dict.fromkeys(cals, 0.305), "many_wide")}}
    md = rep.render(res)
    assert "| one calibration | 2011_09_26/image_02 | 4 | 0.305; 0.300 / 0.310 | 0.010 | 0.300 |" in md
    assert "| one calibration | 2011_09_28/image_03" not in md  # a calibration it never trained on
    assert "| six calibrations | 2011_09_28/image_03 | 4 | 0.410; 0.400 / 0.420 | 0.020 | 0.300 |" in md
    assert "- one calibration, seed 0, 1, on 2011_09_26/image_02's test frames against the best constant depth, abs " \
           "rel difference: +0.005 (95 % interval +0.000 to +0.010" in md
    assert "one test sequence: its frames resampled as if independent" in md
    assert "- On 2011_09_26/image_02's test frames, six calibrations − one calibration: +0.105 (95 % interval +0.100 " \
           "to +0.110" in md and "contradicts the claim (worse by more than 0.010). Claim (the issue's" in md
    # "six wide" pairs with "one calibration" on the first date's frames (rendered the same in both datasets)
    assert "- On 2011_09_26/image_02's test frames, six wide − one calibration: +0.000 (95 % interval -0.005 to " \
           "+0.005" in md and "reproduces (not worse by more than 0.010)" in md


@pytest.mark.slow
def test_a_tiny_pass_end_to_end_reuses_and_verifies_its_runs(rep, tmp_path, monkeypatch):
    out, docs = tmp_path / "out", tmp_path / "docs"
    # the row's networks narrow (tests/disk.py), through its own --set items: its runs train in spawned processes
    table, data, sets, split = rep.P.ROWS["raw"]
    monkeypatch.setitem(rep.P.ROWS, "raw", (table, data, (*sets, NARROW), split))
    args = ["--steps", "2", "--sequences", "3", "--test-sequences", "1", "--frames", "7", "--seeds", "0",
            "--rows", "raw", "--jobs", "1", "--world", "static", "--out", str(out), "--docs", str(docs)]
    assert rep.main(args) == 0
    res = json.loads((docs / "results.json").read_text())
    assert res["pass"]["complete"] and res["pass"]["runs_finished"] == 1
    raw = res["table1"]["raw"]["0"]
    assert set(raw) == {"world", "own", "shared", "validation"} and raw["world"] == "kitti"
    assert raw["own"]["n_pixels"] > raw["shared"]["n_pixels"] > 0
    # every frame's metrics kept, with the world's sequences and best constant frame by frame
    world = res["worlds"]["kitti"]
    n = world["n_test_frames"]
    assert len(raw["own"]["per_frame"]["abs_rel"]) == len(world["sequences"]) == n > 0
    assert len(world["constants"]["own"]["raw"]["per_frame"]) == n
    assert not Path(res["runs"][0]["folder"]).is_absolute()  # relative to the repository
    assert abs(res["floors"]["own"]["raw"]["abs_rel"] - res["floors"]["own"]["rectified"]["abs_rel"]) < 0.005
    assert res["runs"][0]["cpu_seconds"] > 0
    assert "| own |" in (docs / "results.md").read_text()
    (folder,) = [p for p in (out / "train").iterdir() if p.name.startswith("raw-s0-")]
    done = json.loads((folder / "done.json").read_text())
    # another code stamp: the run is checked (its first 2 steps retrained) and reused, not retrained
    (folder / "done.json").write_text(json.dumps({**done, "code_stamp": "0" * 16}))
    assert rep.main(args) == 0
    again = json.loads((folder / "done.json").read_text())
    assert again["verified_stamps"] and again["wall_seconds"] == done["wall_seconds"]
    # a folder of an older key whose config is compatible (a field added since) is checked and adopted
    moved = folder.with_name("raw-s0-" + "0" * 16)
    folder.rename(moved)
    (moved / "done.json").write_text(json.dumps({**again, "key": "0" * 16}))
    assert rep.main(args) == 0
    adopted = json.loads((moved / "done.json").read_text())
    assert adopted["verified_keys"] == [done["key"]] and not any(
        p.name.startswith("raw-s0-") and p != moved for p in (out / "train").iterdir())
    # a different config is a different run
    assert rep.main([*args[:1], "3", *args[2:], "--no-train"]) == 0
    assert json.loads((out / "results_partial.json").read_text())["pass"]["runs_finished"] == 0


def test_a_config_that_only_gained_a_field_is_compatible(rep):
    old = {"data": {"root": "/a", "luts": "/a/l", "size": "224x64", "raw": True}, "optim": {"max_steps": 500},
           "resolved": {"size": [224, 64]}}
    new = {"data": {"root": "/b", "luts": "/b/l", "size": "224x64", "raw": True, "lut": ""},
           "optim": {"max_steps": 500}}
    assert rep.compatible(old, new)
    assert not rep.compatible(old, {**new, "optim": {"max_steps": 400}})
    assert not rep.compatible(old, {**new, "data": {**new["data"], "raw": False}})


def test_adoptable_finds_the_same_row_and_seed_with_a_compatible_config(rep, tmp_path):
    P = rep.P
    run = P.plan([0], 500, ["raw"])[0]
    cfg = {"data": {"root": "/x", "size": "224x64", "lut": ""}, "optim": {"max_steps": 500}}

    def folder(key: str, steps: int, done: bool):
        d = P.run_folder(tmp_path, run, key)
        d.mkdir(parents=True)
        (d / "config.toml").write_text(f'[data]\nsize = "224x64"\n\n[optim]\nmax_steps = {steps}\n')
        if done:
            (d / "done.json").write_text("{}")
        return d

    assert rep.adoptable(tmp_path, run, "new", cfg) is None
    partial = folder("aaa", 500, False)
    folder("bbb", 400, True)  # another step count: not the same run
    assert rep.adoptable(tmp_path, run, "new", cfg) == partial
    finished = folder("ccc", 500, True)
    assert rep.adoptable(tmp_path, run, "new", cfg) == finished
    other_seed = P.plan([1], 500, ["raw"])[0]
    assert rep.adoptable(tmp_path, other_seed, "new", cfg) is None


def test_helpers_of_the_evaluation(rep, tmp_path):
    # every drive of a deployment scene, each line once, in (drive, frame) order
    for name, lines in (("eigen/test", ["d/b_sync 0000000002 l"]),
                        ("eigen_zhou/train", ["d/a_sync 0000000003 l", "d/b_sync 0000000002 l"]),
                        ("eigen_zhou/val", ["d/a_sync 0000000001 l"])):
        f = tmp_path / "splits" / f"{name}_files.txt"
        f.parent.mkdir(parents=True, exist_ok=True)
        f.write_text("\n".join(lines) + "\n")
    got = rep.scene_lines(tmp_path)
    assert [(ln.folder, ln.frame) for ln in got] == [("d/a_sync", 1), ("d/a_sync", 3), ("d/b_sync", 2)]
    assert rep.relative(rep.ROOT / "runs" / "x") == "runs/x"
    assert not Path(rep.relative(tmp_path)).is_absolute()
    assert [rep.base_row(r) for r in ("raw w1", "rectified w12", "raw", "−BS equal CPU")] == \
        ["raw", "rectified", "raw", "−BS equal CPU"]
    m = tmp_path / "metrics.jsonl"
    m.write_text("\n".join(json.dumps(r) for r in (
        {"step": 1, "loss": 0.3}, {"step": 50, "val": {"metrics": {"abs_rel": 0.4}, "best_constant": {"abs_rel": 0.5}}},
        {"step": 100, "val": {"metrics": {"abs_rel": 0.35}}})) + "\n")
    assert rep.validation_curve(m) == [{"step": 50, "abs_rel": 0.4, "best_constant_abs_rel": 0.5},
                                       {"step": 100, "abs_rel": 0.35, "best_constant_abs_rel": None}]
    assert rep.validation_curve(tmp_path / "none.jsonl") == []
