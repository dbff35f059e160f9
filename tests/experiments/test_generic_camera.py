"""experiments/generic_camera.py: the reading of the leave-one-lens-family-out experiment on constructed
per-frame metrics (known answers), the perturbed cameras, the collected per-image files, the report and
bad input."""

from __future__ import annotations

import csv
import dataclasses
import json

import numpy as np
import pytest

from tests.disk import NARROW

from .scripts import load


@pytest.fixture(scope="module")
def G():
    return load("generic_camera")


N_BOOT = 200
BLOCKS = [f"L{k}/seq{s}" for k in (1, 2) for s in (1, 2, 3) for _ in range(4)]  # 2 lenses × 3 drives × 4 frames


def fam(rows: dict[str, dict[str, list]], constant: float | list = 0.5, conds=("nominal",)) -> dict:
    """A held-out family's collected results: ``rows`` = {row: {seed: per-frame values}} on every condition."""
    n = len(BLOCKS)
    const = [constant] * n if np.isscalar(constant) else list(constant)
    return {"lenses": ["L1", "L2"], "blocks": {c: list(BLOCKS) for c in conds},
            "lines": {c: [f"{b}/{i}" for i, b in enumerate(BLOCKS)] for c in conds},
            "constant": {c: const for c in conds},
            "frames": {r: {c: {s: list(v) for s, v in per.items()} for c in conds} for r, per in rows.items()}}


def flat(x: float) -> dict[str, list]:
    return {"0": [x] * len(BLOCKS), "1": [x] * len(BLOCKS)}


def test_goal_reached_when_both_lines_are_cleared(G):
    f = fam({"rays": flat(0.2), "blind": flat(0.4), "own": flat(0.2)})
    c = G.read(f, N_BOOT)["nominal"]
    assert {r: c["learned"][r] for r in G.ROWS} == {"rays": "learned", "blind": "learned", "own": "learned"}
    d = c["vs_rays"]["blind"]
    assert (d.mean, d.lo, d.hi) == pytest.approx((-0.2, -0.2, -0.2))
    assert c["scaled"]["own"].mean == pytest.approx(0.2 - 1.2 * 0.2)
    assert c["scaled"]["blind"].mean == pytest.approx(0.2 - 0.8 * 0.4)
    assert c["ratio"]["own"] == pytest.approx((1.0, 1.0, 1.0), abs=1e-6)
    assert c["ratio"]["blind"] == pytest.approx((0.5, 0.5, 0.5), abs=1e-6)
    assert c["goal"] == {"own": "reached", "blind": "reached", "goal": "reached"}
    assert c["levels"]["constant"].mean == pytest.approx(0.5)


def test_goal_not_reached_above_the_line(G):
    # a = 0.3 against c = 0.2: a − 1.2c = +0.06 on every frame; a = 0.3 against b = 0.35: a − 0.8b = +0.02
    c = G.read(fam({"rays": flat(0.3), "blind": flat(0.35), "own": flat(0.2)}), N_BOOT)["nominal"]
    assert c["goal"] == {"own": "not reached", "blind": "not reached", "goal": "not reached"}
    assert c["ratio"]["own"][0] == pytest.approx(1.5)


def test_nothing_learned_is_inconclusive(G):
    # the camera-conditioned row at the constant's level: no goal can be read from it
    c = G.read(fam({"rays": flat(0.5), "blind": flat(0.9), "own": flat(0.2)}), N_BOOT)["nominal"]
    assert c["learned"]["rays"] == "not shown to have learned"
    assert c["learned"]["blind"] == "worse than the constant"
    assert c["goal"] == {"own": "inconclusive", "blind": "inconclusive", "goal": "inconclusive"}
    # the upper bound not learned makes its part inconclusive, the other part stands
    c = G.read(fam({"rays": flat(0.2), "blind": flat(0.4), "own": flat(0.6)}), N_BOOT)["nominal"]
    assert c["goal"] == {"own": "inconclusive", "blind": "reached", "goal": "inconclusive"}


def test_noise_around_the_line_is_not_shown(G):
    # a = 1.2·c on average, with frame noise of ±0.05 and opposite seeds: the interval holds 0
    rng = np.random.default_rng(0)
    noise = rng.normal(0, 0.05, len(BLOCKS))
    rows = {"rays": {"0": list(0.24 + noise), "1": list(0.24 - noise)}, "own": flat(0.2), "blind": flat(0.6)}
    c = G.read(fam(rows), N_BOOT)["nominal"]
    d = c["scaled"]["own"]
    assert d.lo < 0 < d.hi and c["goal"]["own"] == "not shown"
    assert c["goal"]["blind"] == "reached" and c["goal"]["goal"] == "not shown"
    # the ratio's interval: the point estimate inside; at each end the interval of a − r·c touches 0
    r, lo, hi = c["ratio"]["own"]
    assert r == pytest.approx(1.2) and lo < r < hi
    f = fam(rows)
    assert G.difference(f, "rays", "own", "nominal", lo, N_BOOT).lo == pytest.approx(0.0, abs=1e-6)
    assert G.difference(f, "rays", "own", "nominal", hi, N_BOOT).hi == pytest.approx(0.0, abs=1e-6)


def test_change_from_nominal_is_paired_frame_by_frame(G):
    conds = ("nominal", "focal +10%")
    f = fam({"rays": flat(0.2), "blind": flat(0.4), "own": flat(0.2)}, conds=conds)
    f["frames"]["rays"]["focal +10%"] = flat(0.25)
    c = G.read(f, N_BOOT)
    ch = c["focal +10%"]["change"]
    assert (ch["rays"].mean, ch["rays"].lo, ch["rays"].hi) == pytest.approx((0.05, 0.05, 0.05))
    assert ch["blind"].mean == 0.0 and ch["blind"].lo == ch["blind"].hi == 0.0
    assert c["focal +10%"]["goal"]["own"] == "not reached"  # 0.25 > 1.2 × 0.2
    assert "change" in c["nominal"] and c["nominal"]["change"] == {}
    f["lines"]["focal +10%"] = f["lines"]["focal +10%"][::-1]
    with pytest.raises(ValueError, match="other frames"):
        G.change(f, "rays", "focal +10%", N_BOOT)


def test_perturbed_camera(G):
    from urdn_cli.cameras import Camera

    cam = Camera("double_sphere", {"fx": 46.0, "fy": 45.9, "cx": 60.5, "cy": 47.7, "xi": -0.2, "alpha": 0.6}, 128, 96)
    ray = np.array([[0.3, -0.2, 1.0]])
    uv, _ = cam.project(ray)
    f = G.perturbed_camera(cam, "focal", 0.10)
    assert f.params["fx"] == pytest.approx(46.0 * 1.1) and f.params["fy"] == pytest.approx(45.9 * 1.1)
    uv2, _ = f.project(ray)
    np.testing.assert_allclose(np.asarray(uv2) - [60.5, 47.7], 1.1 * (np.asarray(uv) - [60.5, 47.7]), rtol=1e-9)
    p = G.perturbed_camera(cam, "principal", -0.05)
    assert (p.params["cx"], p.params["cy"]) == pytest.approx((60.5 - 6.4, 47.7 - 4.8))
    assert p.params["fx"] == 46.0
    poly = Camera("polynomial", {"k1": 40.0, "k2": -3.0, "k3": 4.0, "k4": -0.5, "cx": 63.5, "cy": 47.5,
                                 "aspect_ratio": 1.0}, 128, 96)
    assert G.perturbed_camera(poly, "focal", -0.1).params["k2"] == pytest.approx(-2.7)


def test_run_settings_hold_out_and_camera_input(G):
    a = G.run_settings("rays", "double_sphere", 1, 300, (128, 96))
    assert "data.lenses=-double_sphere" in a and "model.camera_input=rays" in a and "run.seed=1" in a
    assert "model.camera_input=none" in G.run_settings("blind", "double_sphere", 0, 300, (128, 96))
    own = G.run_settings("own", "double_sphere", 0, 300, (128, 96))
    assert "data.lenses=double_sphere" in own and "model.camera_input=rays" in own
    jobs = G.plan_runs(["double_sphere"], [0, 1], 300, {"lenses": 12, "size": [128, 96]}, "abc")
    assert [(j["row"], j["seed"]) for j in jobs] == [(r, s) for s in (0, 1) for r in G.ROWS]
    assert len({j["key"] for j in jobs}) == 6
    other = G.plan_runs(["double_sphere"], [0], 300, {"lenses": 12, "size": [128, 96]}, "abd")
    assert other[0]["key"] != jobs[0]["key"]


def _write_csv(path, rows):
    path.parent.mkdir(parents=True, exist_ok=True)
    with open(path, "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=["index", "line", "sequence", "abs_rel", "constant_abs_rel"])
        w.writeheader()
        w.writerows(rows)


def test_collect_orders_frames_by_lens_and_checks_they_match(G, tmp_path):
    jobs = G.plan_runs(["double_sphere"], [0, 1], 10, {"lenses": 12, "size": [128, 96]}, "s")
    for j in jobs:
        folder = tmp_path / "train" / j["name"]
        (folder).mkdir(parents=True)
        (folder / G.DONE).write_text("{}")
        for cond in G.CONDITIONS:
            for k, lens in enumerate(("L1", "L2")):
                v = 0.1 * (k + 1) + 0.01 * j["seed"]
                _write_csv(folder / "eval" / f"{lens}__{G.slug(cond)}.csv",
                           [{"index": i, "line": f"{i:05d}", "sequence": f"ids {i // 2}", "abs_rel": v,
                             "constant_abs_rel": 0.5} for i in range(4)])
    res = G.collect(tmp_path, jobs, {"double_sphere": ["L2", "L1"]})["double_sphere"]
    assert res["blocks"]["nominal"][:2] == ["L2/ids 0", "L2/ids 0"] and res["blocks"]["nominal"][4] == "L1/ids 0"
    assert res["frames"]["own"]["focal -10%"]["1"] == pytest.approx([0.21] * 4 + [0.11] * 4)
    assert res["constant"]["nominal"] == [0.5] * 8
    # a run scored on other frames is refused
    bad = tmp_path / "train" / jobs[-1]["name"] / "eval" / f"L1__{G.slug('nominal')}.csv"
    _write_csv(bad, [{"index": 0, "line": "99999", "sequence": "ids 0", "abs_rel": 0.1, "constant_abs_rel": 0.5}] * 4)
    with pytest.raises(RuntimeError, match="other frames"):
        G.collect(tmp_path, jobs, {"double_sphere": ["L2", "L1"]})


def _res(G, f: dict) -> dict:
    runs = [{"family": "double_sphere", "row": r, "seed": s, "steps": 10, "key": "k", "cpu_seconds": 60.0,
             "wall_seconds": 90.0, "eval_cpu_seconds": 5.0, "output": "distance", "code_stamp": "s", "settings": []}
            for s in (0, 1) for r in G.ROWS]
    return {"format": G.FORMAT, "command": "python experiments/generic_camera.py --steps 10", "code_stamp": "s",
            "options": {"steps": 10, "seeds": [0, 1], "holdout": ["double_sphere"], "lenses": 12, "size": [128, 96],
                        "data_seed": 0, "sequences": 7, "frames": 16, "test_sequences": 3, "jobs": 2, "threads": 1},
            "runs": runs, "families": {"double_sphere": f}, "failed": [],
            "cpu_seconds": {"render": 100.0, "train": 360.0, "eval": 30.0, "reading": 0.0}}


@pytest.mark.slow
def test_docs_written_from_results(G, tmp_path):
    conds = ("nominal", "principal point +5%")
    f = fam({"rays": flat(0.2), "blind": flat(0.4), "own": flat(0.2)}, conds=conds)
    paths = G.write_docs(_res(G, f), tmp_path / "docs")
    md = (tmp_path / "docs" / "generic_camera.md").read_text()
    assert [p.name for p in paths] == ["generic_camera.md", "generic_camera.json", "generic_camera.png"]
    assert "| nominal | 0.200 [0.200, 0.200] | 0.400 [0.400, 0.400] | 0.200 [0.200, 0.200] | 0.500 [0.500, 0.500] " \
           "| -0.200 [-0.200, -0.200] | +0.000 [+0.000, +0.000] | -0.300 [-0.300, -0.300] |" in md
    assert "- (a)/(c) = 1.00 (95 % interval 1.00 to 1.00)" in md and "The goal as a whole: **reached**" in md
    assert "| principal point +5% | +0.000 [+0.000, +0.000] |" in md
    assert "CPU time of the pass: 8.2 CPU-minutes" in md or "CPU time of the pass: 8.1 CPU-minutes" in md
    js = json.loads((tmp_path / "docs" / "generic_camera.json").read_text())
    assert js["readings"]["double_sphere"]["nominal"]["goal"]["goal"] == "reached"
    for p in paths[:2]:
        assert str(tmp_path) not in p.read_text()
    assert (tmp_path / "docs" / "generic_camera.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


@pytest.mark.parametrize("argv, what", [
    (["--seeds", "0,0"], "repeated"),
    (["--seeds", "0"], "at least two"),
    (["--steps", "-5"], "--steps must be at least 1"),
    (["--holdout", "fisheye"], "lens families"),
    (["--size", "100x64"], "multiples of 32"),
    (["--lenses", "6"], "two lenses of every family"),
])
def test_bad_input_is_one_line_exit_2_nothing_written(G, tmp_path, capsys, argv, what):
    out = tmp_path / "out"
    assert G.main([*argv, "--out", str(out), "--docs", str(tmp_path / "docs")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and what in err[0]
    assert not out.exists() and not (tmp_path / "docs").exists()


@pytest.mark.slow
def test_perturbed_lens_renders_the_same_frames_through_the_perturbed_calibration(G, tmp_path):
    from urdn_cli.cameras import Camera
    from urdn_cli.data.synthetic.lens_zoo import draw_lens

    lens = draw_lens(5, (64, 64), 0)
    zoo = tmp_path / "zoo"
    (zoo / "calibrations").mkdir(parents=True)
    (zoo / "calibrations" / f"{lens.name}.yaml").write_text(lens.camera.to_yaml())
    spec = {"lenses": 12, "size": [64, 64], "seed": 0, "sequences": 3, "frames": 4, "test_sequences": 1}
    rows = [{"name": lens.name, "dataset": lens.name, "calibration": f"calibrations/{lens.name}.yaml"}]
    sets, cpu = G.ensure_perturbed(tmp_path, zoo, spec, rows, ["nominal", "focal +10%"])
    assert list(sets) == ["nominal", "focal +10%"] and cpu > 0
    folder = sets["focal +10%"][lens.name]
    assert folder.name == f"{lens.name}__focal_plus10"
    assert len({G.slug(c) for c in G.CONDITIONS}) == len(G.CONDITIONS)
    cam = Camera.from_yaml((folder.parent / f"{folder.name}.yaml").read_text())
    assert cam.params["fx"] == pytest.approx(1.1 * lens.camera.params["fx"])
    assert cam.params["cx"] == lens.camera.params["cx"]
    test = (folder / "splits" / "eigen" / "test_files.txt").read_text().split()
    assert test and len(test) >= 2
    again, cpu2 = G.ensure_perturbed(tmp_path, zoo, spec, rows, ["nominal", "focal +10%"])
    assert again == sets and cpu2 == pytest.approx(cpu)  # rendered once; its CPU time recorded


@pytest.mark.slow
def test_end_to_end_two_steps_then_reused(G, tmp_path, capsys, monkeypatch):
    out, docs = tmp_path / "out", tmp_path / "docs"
    # the runs' networks narrow (tests/disk.py), through their own --set items: they train in `urdn train` processes
    full = G.run_settings
    monkeypatch.setattr(G, "run_settings", lambda *a: [*full(*a), NARROW])
    # and the zoo's LiDAR every 0.72° of azimuth, not 0.09° (its .bin files were 0.5 of the test's 0.75 GB)
    options = G._synth_options
    monkeypatch.setattr(G, "_synth_options", lambda *a, **k: dataclasses.replace(options(*a, **k),
                                                                                  lidar_azimuth_step=0.72))
    argv = ["--steps", "2", "--seeds", "0,1", "--size", "64x64", "--sequences", "3", "--frames", "4",
            "--test-sequences", "1", "--jobs", "2", "--conditions", "nominal,focal +10%", "--out", str(out),
            "--docs", str(docs)]
    assert G.main(argv) == 0
    js = json.loads((docs / "generic_camera.json").read_text())
    assert sorted((r["row"], r["seed"]) for r in js["runs"]) == sorted((r, s) for r in G.ROWS for s in (0, 1))
    assert all(r["cpu_seconds"] > 0 and r["eval_cpu_seconds"] > 0 for r in js["runs"])
    fam = js["families"]["double_sphere"]
    assert len(fam["lenses"]) == 2 and all(ln.endswith("double_sphere") for ln in fam["lenses"])
    n = len(fam["blocks"]["nominal"])
    assert n > 0 and fam["blocks"]["focal +10%"] == fam["blocks"]["nominal"]
    for row in G.ROWS:
        seeds = {c: sorted(v) for c, v in fam["frames"][row].items()}
        assert seeds == {"nominal": ["0", "1"], "focal +10%": ["0", "1"]}
        assert all(len(v) == n for v in fam["frames"][row]["nominal"].values())
    # the camera-blind row trained without camera input; (c) on the held-out family alone
    settings = {(r["row"], r["seed"]): r["settings"] for r in js["runs"]}
    assert "model.camera_input=none" in settings[("blind", 0)] and "data.lenses=double_sphere" in settings[("own", 1)]
    md = (docs / "generic_camera.md").read_text()
    assert "## Held out: double_sphere" in md and "| focal +10% |" in md and str(tmp_path) not in md
    capsys.readouterr()
    assert G.main(argv) == 0  # every run reused: nothing trains again
    assert "(6 finished)" in capsys.readouterr().out
