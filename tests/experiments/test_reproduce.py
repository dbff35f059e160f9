"""experiments/reproduce.py: seeds, seed means, and the generated reading, on fabricated results."""

from __future__ import annotations

import importlib.util
import json
from argparse import Namespace
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]


@pytest.fixture(scope="module")
def rep():
    spec = importlib.util.spec_from_file_location("reproduce", ROOT / "experiments" / "reproduce.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def report(abs_rel: float, a1: float = 0.7) -> dict:
    m = {"abs_rel": abs_rel, "sq_rel": 2.0, "rmse": 6.0, "rmse_log": 0.35, "a1": a1, "a2": 0.85, "a3": 0.9}
    return {"metrics": m}


def runs_for(names: list[str], seeds: list[int], val: float = 0.25, const: float = 0.5) -> dict:
    summary = {"steps": 500, "seconds": 100.0,
               "validation": {"metrics": {"abs_rel": val}, "best_constant": {"abs_rel": const}}}
    return {n: {s: (Path(f"/x/{n}/{s}.pt"), summary) for s in seeds} for n in names}


RAW, RECT = "raw distorted (brown_conrady), eval raw", "rectified pinhole (rectilinear), eval rectified"


def test_parse_seeds(rep):
    assert rep.parse_seeds("2, 0,2,1") == [0, 1, 2]
    with pytest.raises(SystemExit, match="--seeds"):
        rep.parse_seeds("0,one")
    with pytest.raises(SystemExit, match="no seed"):
        rep.parse_seeds(" , ")


def test_seed_mean_and_row(rep):
    reps = [report(0.30, a1=0.6), report(0.34, a1=0.8)]
    m = rep.mean_metrics(reps)
    assert m["abs_rel"] == pytest.approx(0.32)
    assert m["a1"] == pytest.approx(0.7)
    row = rep.fmt_row("full", reps)
    assert row.startswith("| full | 0.320 | 2.000 |")
    assert row.endswith("| 0.300 / 0.340 |")


def test_reading_compares_ablations_with_the_seed_spread(rep):
    seeds = [0, 1]
    full = [report(0.30), report(0.34)]  # spread 0.04
    t1 = {RAW: full, RECT: [report(0.36), report(0.33)]}
    t2 = {"full": full, "no backward sequence": [report(0.40), report(0.41)],
          "no super-resolution": [report(0.31), report(0.33)],
          "no cross-sequence consistency": [report(0.25), report(0.26)]}
    runs = runs_for(["raw", "rectified"], seeds)
    text = "\n".join(rep.reading(t1, t2, [], runs, seeds))
    assert "0.250 against 0.500, 0.250 against 0.500 — it has learned geometry" in text
    # raw 0.320 vs rectified 0.345: -7 %, within 10 %: matches; raw wins on seed 0 only
    assert "raw at or below rectified for 1 of 2" in text and "raw matches rectified here" in text
    assert "no backward sequence: abs_rel 0.405 (+0.085 vs full; beyond the full model's seed spread of 0.040) " \
           "— worse, as the paper reports." in text
    assert "no super-resolution: abs_rel 0.320 (+0.000 vs full; the full model alone spans 0.300–0.340" in text
    assert "within the seed-to-seed spread" in text
    assert "no cross-sequence consistency: abs_rel 0.255 (-0.065 vs full; beyond" in text
    assert "better than the full model, unlike the paper." in text


def test_reading_with_one_seed_does_not_claim_a_spread(rep):
    t1 = {RAW: [report(0.30)], RECT: [report(0.40)]}
    t2 = {"full": [report(0.30)], "no super-resolution": [report(0.29)]}
    text = "\n".join(rep.reading(t1, t2, [], runs_for(["raw"], [0], val=0.45), [0]))
    assert "has not beaten a constant for every seed" in text
    assert "raw is better than rectified" in text
    assert "(-0.010 vs full; one seed) — not worse at this budget" in text
    assert "seed-to-seed spread" not in text


def test_write_results_tables_and_json(rep, tmp_path):
    seeds = [0, 1]
    full = [report(0.30), report(0.34)]
    t1 = {RAW: full, RECT: [report(0.36), report(0.33)]}
    t2 = {"full": full}
    deploy = [{"focal": f, "n": 3, "raw": report(0.3)["metrics"], "rectified": report(0.35)["metrics"],
               "raw_seeds": [0.29, 0.31], "rectified_seeds": [0.34, 0.36]} for f in rep.PERTURB]
    runs = runs_for(["raw", "rectified"], seeds)
    pngs = rep.plots(tmp_path, t1, t2, deploy)
    assert all((tmp_path / p).stat().st_size > 1000 for p in pngs.values())
    args = Namespace(steps=500, minutes_per_run=4.0, seed=0, sequences=5, frames=30, jobs=2, threads=1, docs=tmp_path)
    rep.write_results(tmp_path, args, seeds, t1, t2, deploy, [("cam", 0.15)], runs, 500, 500, pngs, 60.0)
    md = (tmp_path / "results.md").read_text()
    assert f"--steps 500 --seed 0 --seeds 0,1 --docs {tmp_path.resolve()}`" in md
    args.runs = "raw,rectified"
    rep.write_results(tmp_path, args, seeds, t1, t2, deploy, [("cam", 0.15)], runs, 500, 500, pngs, 60.0)
    assert f"--seeds 0,1 --runs raw,rectified --docs {tmp_path.resolve()}`" in (tmp_path / "results.md").read_text()
    assert rep._docs_flag(ROOT / "docs") == "" and rep._docs_flag(ROOT / "docs" / "x") == " --docs docs/x"
    assert "| abs_rel, seed 0,1 |" in md
    assert "| +2% | 0.300 | 0.700 | 0.350 | 0.700 | 0.290 / 0.310 | 0.340 / 0.360 |" in md
    assert "| raw | 1 | 500 | 100 | 0 |" in md
    assert "(2 run(s) at a time, 1 CPU thread(s) each)" in md and "(500 steps per run, 2 seed(s))" in md
    js = json.loads((tmp_path / "results.json").read_text())
    assert js["seeds"] == [0, 1]
    assert js["table1"][RAW]["mean"]["abs_rel"] == pytest.approx(0.32)
    assert [r["abs_rel"] for r in js["table1"][RAW]["per_seed"]] == [0.30, 0.34]
