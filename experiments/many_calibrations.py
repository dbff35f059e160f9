"""One training run over six KITTI calibrations (3 dates × cameras 02 and 03), as the Eigen-Zhou split spans.

    python experiments/many_calibrations.py [--steps 500] [--out experiments/runs/many_calibrations]
                                            [--docs docs/many_calibrations.md] [--threads 1]

1. ``urdn synth --layout kitti --dates 3 --stereo``: 4 drives per date, every date and camera its own
   raw calibration (2011_09_26 as KITTI's, the other dates perturbed by a few per cent), Monodepth2's
   split files (train and val on drives 1–3 of each date; test on drive 4, both cameras).
2. One ``tiny`` run on raw frames with mixed batches (each sample warped with its own calibration),
   the demo's short-budget schedule (batch 2, peak lr 2e-3) at 192×64.
3. ``urdn eval`` on the test split, LiDAR projected through each frame's own date and camera: the
   metrics of every calibration and of the whole split, and each calibration's best constant depth
   (the single depth that minimises abs rel on that calibration's test frames); whether the run beats it
   is the paired bootstrap of its per-frame abs rel against the constant's (``experiments/stats.py``).

Writes ``OUT/results.json`` and the markdown report ``--docs``.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "experiments"))

import reading as R  # noqa: E402
import stats as S  # noqa: E402

from urdn_cli.fsutil import write_text_atomic  # noqa: E402
from urdn_cli.train.run_folder import RunFolder  # noqa: E402

RENDER = (384, 128)
TRAIN = (192, 64)
SHORT_BUDGET = ["optim.batch_size=2", "optim.lr=2e-3"]


def log(msg: str) -> None:
    print(f"[{time.strftime('%H:%M:%S')}] {msg}", flush=True)


def synth(data: Path, seed: int, dates: int, sequences: int, frames: int, threads: int) -> dict:
    from urdn_cli.data.synthetic.writer import SynthOptions, synthesize

    if (data / "splits").is_dir():
        return {"reused": str(data)}
    return synthesize(SynthOptions(out=data, camera="kitti", size=RENDER, sequences=sequences, frames=frames,
                                   seed=seed, dates=dates, stereo=True, lidar_azimuth_step=0.18, threads=threads))


def train(data: Path, run_dir: Path, steps: int, seed: int) -> dict:
    from urdn_cli.train.config import build
    from urdn_cli.train.trainer import Trainer
    from urdn_cli.train.training_data import open_training_data

    done = run_dir / "summary.json"
    if done.exists():
        return json.loads(done.read_text())
    sets = [f"data.size={TRAIN[0]}x{TRAIN[1]}", f"optim.max_steps={steps}", f"run.seed={seed}",
            "run.sample_every=100000", "run.val_max_images=36", f"data.luts={run_dir.parent / 'luts'}",
            *SHORT_BUDGET]
    cfg = build("tiny", {}, None, sets, {"data": {"root": str(data)}})
    td = open_training_data(cfg)
    log(f"training on {len(td.train)} samples of {len(td.cameras)} calibrations for {steps} steps")
    t = time.perf_counter()
    summary = Trainer(cfg, run_dir, td).run()
    summary["train_seconds"] = time.perf_counter() - t
    summary["calibrations"] = len(td.cameras)
    write_text_atomic(done, json.dumps(summary, indent=2, default=str) + "\n")
    return summary


def against_constant(per_image: list[dict], seed: int, key: str | None = None, n_boot: int = 4000) -> S.Difference:
    """The run's per-frame abs rel against the best constant's on the same frames (``key``: one
    calibration's frames and its own constant; None: every frame and the split's constant)."""
    rows = [r for r in per_image if key is None or r["calibration"] == key]
    ref = "constant_abs_rel" if key is None else "calibration_constant_abs_rel"
    return S.paired_difference([S.Pair([r[ref] for r in rows], [r["abs_rel"] for r in rows],
                                       [r["sequence"] for r in rows], seed)], n_boot)


def report_md(res: dict) -> str:
    ev = res["eval"]
    rows = ["| calibration | test images | abs_rel | rmse (m) | a1 | best constant abs_rel | run − constant "
            "[95 % interval] | learned |", "| --- | --- | --- | --- | --- | --- | --- | --- |"]
    per_image = res.get("per_image") or []
    lines = []
    for key, r in [*ev["by_calibration"].items(), (None, ev)]:
        m, c = r["metrics"], r["best_constant"]["abs_rel"]
        d = against_constant(per_image, res["seed"], key) if per_image else None
        cells = "| | |" if d is None else f"| {d.mean:+.3f} [{d.lo:+.3f}, {d.hi:+.3f}] | {R.learned(d)} |"
        rows.append(f"| {key or '**all**'} | {r['n_images']} | {m['abs_rel']:.3f} | {m['rmse']:.2f} | {m['a1']:.3f} | "
                    f"{c:.3f} {cells}")
        if d is not None:
            lines.append(R.against_constant(d, key or "every calibration"))
    tr = res["train"]
    cams = res.get("cameras", {})
    cam_rows = ["| date | camera | fx | fy | cx | cy | k1 | k2 |", "| --- | --- | --- | --- | --- | --- | --- | --- |"]
    for date, per in cams.items():
        for cid, c in per.items():
            p = c["params"]
            cam_rows.append(f"| {date} | {cid} | {p['fx']:.2f} | {p['fy']:.2f} | {p['cx']:.2f} | {p['cy']:.2f} | "
                            f"{p['k1']:.4f} | {p['k2']:.4f} |")
    return "\n".join([
        "# Many calibrations in one run (synthetic KITTI layout, 3 dates × 2 cameras)",
        "",
        f"Generated by `python experiments/many_calibrations.py --steps {res['steps']}` (seed {res['seed']}, "
        f"{res['threads']} torch thread(s)). {tr['calibrations']} raw calibrations, one `tiny` run on the raw "
        f"frames at {TRAIN[0]}×{TRAIN[1]} with mixed batches (every sample warped with its own calibration's rays "
        f"and projection), batch 2, peak lr 2e-3, {tr['steps']} steps in {tr['train_seconds'] / 60:.1f} min.",
        "",
        "Test split: the fourth drive of every date, both cameras; LiDAR projected through each frame's own date "
        "and camera calibration; z-depth, 80 m cap, Garg crop, no median scaling. The best constant of a "
        "calibration is the one depth that minimises abs rel on that calibration's test frames.",
        "",
        *rows,
        "",
        "Reading (one seed: the intervals hold the test frames' variance only; one test drive per calibration):",
        "",
        *lines,
        "",
        f"Rendered calibrations (at {RENDER[0]}×{RENDER[1]}):",
        "",
        *cam_rows,
        "",
    ])


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--steps", type=int, default=500)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--dates", type=int, default=3)
    ap.add_argument("--sequences", type=int, default=4, help="drives per date")
    ap.add_argument("--frames", type=int, default=20)
    ap.add_argument("--threads", type=int, default=1)
    ap.add_argument("--out", type=Path, default=ROOT / "experiments" / "runs" / "many_calibrations")
    ap.add_argument("--docs", type=Path, default=ROOT / "docs" / "many_calibrations.md")
    a = ap.parse_args()
    import torch

    torch.set_num_threads(a.threads)
    from urdn_cli.evaluate.pipeline import evaluate

    data = a.out / "data"
    log(f"synthesising {a.dates} dates × {a.sequences} drives × {a.frames} frames, cameras 02 and 03 → {data}")
    s = synth(data, a.seed, a.dates, a.sequences, a.frames, a.threads)
    tr = train(data, a.out / "run", a.steps, a.seed)
    log(f"trained {tr['steps']} steps; evaluating the test split per calibration")
    ev = evaluate(data, split="eigen", checkpoint=RunFolder(a.out / "run").last, details=True)
    from urdn_cli.data import open_dataset

    ds = open_dataset(data, "eigen", "test", size=RENDER, min_speed=0.0)
    cams = {}
    for key, cam in ds.native_cameras.items():
        date, cid = key.split("/")[:2]
        cams.setdefault(date, {})[cid] = cam.to_dict()
    res = {"steps": a.steps, "seed": a.seed, "threads": a.threads, "synth": s, "train": tr, "eval": ev.report,
           "per_image": ev.per_image, "cameras": cams}
    write_text_atomic(a.out / "results.json", json.dumps(res, indent=2, default=str) + "\n")
    write_text_atomic(a.docs, report_md(res))
    log(f"wrote {a.out / 'results.json'} and {a.docs}")
    for key, r in ev.report["by_calibration"].items():
        log(f"{key}: abs_rel {r['metrics']['abs_rel']:.3f} (best constant {r['best_constant']['abs_rel']:.3f})")


if __name__ == "__main__":
    main()
