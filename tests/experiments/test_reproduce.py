"""experiments/reproduce.py: seeds, the one-calibration split, the run-reuse checks, and docs/results.md
rendered from a fabricated results.json (every number in it comes from there)."""

from __future__ import annotations

import importlib.util
import json
import sys
from pathlib import Path

import pytest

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


def _results() -> dict:
    val = {"abs_rel": 0.25, "best_constant_abs_rel": 0.5}
    t1 = {"raw": {"0": {"own": _m(0.30), "shared": _m(0.28), "validation": val},
                  "1": {"own": _m(0.34), "shared": _m(0.30), "validation": val}},
          "rectified": {"0": {"own": _m(0.40), "shared": _m(0.29), "validation": val},
                        "1": {"own": _m(0.41), "shared": _m(0.31), "validation": val}}}
    t2 = {"−BS": {"0": {"own": _m(0.40)}, "1": {"own": _m(0.41)}},
          "−BS −SR": {"0": {"own": _m(0.40)}, "1": {"own": _m(0.42)}}}
    floors = {v: {c: {**_m(0.015), "n_pixels": 100} for c in ("raw", "rectified")} for v in ("own", "shared")}
    runs = [{"row": "raw", "seed": 0, "key": "abc", "steps": 500, "cpu_seconds": 1500.0, "wall_seconds": 3000.0,
             "skipped_steps": 0}]
    return {"pass": {"steps": 500, "seeds": [0, 1], "data_seed": 0, "sequences": 5, "frames": 30, "jobs": 2,
                     "threads": 1, "code_stamp": "st", "runs_finished": 1, "runs_total": 18,
                     "cpu_seconds_train": 7200.0, "cpu_seconds_eval": 60.0},
            "runs": runs, "table1": t1, "table2": t2, "floors": floors,
            "floors_monodepth2_defaults": {"raw": _m(0.045), "rectified": _m(0.062)}, "n_test_frames": 28,
            "fisheye": {"fisheye": {"0": {"lidar": _m(0.46), "validation": {"abs_rel": 1.878,
                                                                            "best_constant_abs_rel": 0.483}},
                                    "1": {"lidar": _m(0.50), "validation": {"abs_rel": 1.5,
                                                                            "best_constant_abs_rel": 0.483}}}},
            "many": {}, "fov_cropped": [["cam", 0.15]]}


def test_render_reads_every_row_against_the_seed_spread(rep):
    md = rep.render(_results())
    assert "--steps 500 --seeds 0,1 --seed 0`" in md
    assert "CPU time of the pass: 2.00 h for its 1 runs" in md and "plus 1.0 min for evaluating" in md
    # table 1: own view, raw better by 0.085 beyond the spread 0.04 (0.30/0.34 against 0.40/0.41)
    assert "| own | 0.015 | 0.015 | 0.320; 0.300 / 0.340 | 0.405; 0.400 / 0.410 | -0.085 | 0.040 | raw better beyond " \
           "the spread |" in md
    assert "| shared | 0.015 | 0.015 | 0.290; 0.280 / 0.300 | 0.300; 0.290 / 0.310 | -0.010 | 0.020 | raw better, " \
           "within the spread |" in md
    assert "the floors are 0.045 raw and 0.062 rectified" in md and "+0.017 abs rel" in md
    # table 2, cumulative: each row against the row above
    assert "| −BS | 0.405 | 0.400 / 0.410 | full | +0.085 | 0.040 | reproduced |" in md
    assert "| −BS −SR | 0.410 | 0.400 / 0.420 | −BS | +0.005 | 0.020 | not reproduced |" in md
    assert "| −BS −SR −CSDCL | not run |" in md
    assert "- −BS −SR against −BS: 0.410 against 0.405 (+0.005; seed spread 0.020) — within the seed spread" in md
    # the fisheye run as measured
    assert "1.878 against 0.483 (3.9×), 1.500 against 0.483 (3.1×): every seed is worse than the constant" in md
    assert "| 0.480; 0.460 / 0.500 | 0.040 | 1.878 / 1.500 | 0.483 / 0.483 | 3.89× / 3.11× |" in md
    assert "| raw | 0 | 500 | 1500 | 3000 | 0 | `abc` |" in md
    assert "Not every run trained" not in md
    assert "seed 0's LiDAR abs rel 0.460; seed 1's LiDAR abs rel 0.500 are reported as measured, but they are not" in md
    res = _results()
    res["fisheye"]["fisheye"]["1"]["validation"]["abs_rel"] = 0.432
    md = rep.render(res)
    assert "seed 1 is below it by 11%, short of the 20%" in md
    assert "- seed 0's LiDAR abs rel 0.460 is reported as measured, but it is not a learned model's" in md
    assert "each scale's loss at its own size against" not in md  # one fisheye row: nothing to compare
    val = {"abs_rel": 0.37, "best_constant_abs_rel": 0.483}
    res["fisheye"]["fisheye native"] = {k: {"lidar": _m(v), "validation": val} for k, v in (("0", 0.17), ("1", 0.19))}
    md = rep.render(res)
    assert "- LiDAR abs rel, each scale's loss at its own size against the full-resolution loss: 0.180 against " \
           "0.480 (-0.300; seed spread 0.040) — better beyond the seed spread" in md
    res = _results()
    res["runs"][0]["steps"] = 360
    assert "**Not every run trained the pass's 500 steps:** raw seed 0 (360)." in rep.render(res)


def test_plots_write_a_png(rep, tmp_path):
    res = _results()
    res["deployment"] = [{"focal": f, "raw": _m(0.3), "rectified": _m(0.35), "raw_seeds": [0.29, 0.31],
                          "rectified_seeds": [0.34, 0.36]} for f in rep.PERTURB]
    names = rep.plots(tmp_path, res)
    assert all((tmp_path / n).stat().st_size > 5000 for n in names)


def test_render_many_calibrations_scores_each_run_on_its_own_frames(rep):
    def ev(vals: dict) -> dict:
        return {"all": _m(sum(vals.values()) / len(vals)), "best_constant": {"abs_rel": 0.44},
                "by_calibration": {k: {"n_images": 4, "metrics": _m(v), "best_constant": {"abs_rel": 0.3}}
                                   for k, v in vals.items()}}
    res = _results()
    cals = ["2011_09_28/image_03", "2011_09_26/image_03", "2011_09_26/image_02"]
    res["many"] = {"six calibrations": {"0": ev(dict.fromkeys(cals, 0.40)), "1": ev(dict.fromkeys(cals, 0.42))},
                   "one calibration": {"0": ev(dict(zip(cals, (0.9, 0.8, 0.30), strict=True))),
                                       "1": ev(dict(zip(cals, (0.9, 0.8, 0.31), strict=True)))}}
    md = rep.render(res)
    assert "| one calibration | 2011_09_26/image_02 | 4 | 0.305; 0.300 / 0.310 | 0.010 | 0.300 |" in md
    assert "| one calibration | 2011_09_28/image_03" not in md  # a calibration it never trained on
    assert "| six calibrations | 2011_09_28/image_03 | 4 | 0.410; 0.400 / 0.420 | 0.020 | 0.300 |" in md
    assert "- one calibration, seed 0, 1, on 2011_09_26/image_02's test frames against their best constant: 0.300 " \
           "against 0.300 (1.0×), 0.310 against 0.300 (1.0×): not every seed beats the constant clearly — seed 0 is " \
           "worse than the constant (1.00× its abs rel" in md
    assert "- On 2011_09_26/image_02's test frames, six calibrations against one: 0.410 against 0.305 (+0.105; " \
           "seed spread 0.020) — worse beyond the seed spread: not reproduced. Claim (the issue's" in md


@pytest.mark.slow
def test_a_tiny_pass_end_to_end_reuses_and_verifies_its_runs(rep, tmp_path):
    out, docs = tmp_path / "out", tmp_path / "docs"
    args = ["--steps", "2", "--sequences", "3", "--test-sequences", "1", "--frames", "5", "--seeds", "0",
            "--rows", "raw", "--jobs", "1", "--world", "static", "--out", str(out), "--docs", str(docs)]
    assert rep.main(args) == 0
    res = json.loads((docs / "results.json").read_text())
    assert res["pass"]["complete"] and res["pass"]["runs_finished"] == 1
    raw = res["table1"]["raw"]["0"]
    assert set(raw) == {"own", "shared", "validation"} and raw["own"]["n_pixels"] > raw["shared"]["n_pixels"] > 0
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
