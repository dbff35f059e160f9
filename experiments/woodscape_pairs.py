"""What the backward sequence and cross-sequence consistency are worth with WoodScape's two-frame pairs.

    python experiments/woodscape_pairs.py [--steps 600] [--seeds 0,1] [--out experiments/runs/woodscape_pairs]
                                          [--docs docs/woodscape_pairs.md]

The release holds (previous, current) pairs only, so with no frame t+1 the forward sequence is t−1
reconstructing t, the backward sequence is t reconstructing t−1, and consistency compares the two
frames' depths. One synthetic release (``urdn synth --layout woodscape_release``: four cameras), three
``tiny`` runs per seed with the same steps: everything on; no backward sequence; neither backward
sequence nor consistency. Each is evaluated on the held-out sequence (distance, 40 m cap), per
camera and in total, against the best constant. The reading (``reading``) comes from the paired
bootstrap of the per-frame abs rel (``experiments/stats.py``, ``experiments/reading.py``): each variant
against the best constant on the same frames, then against everything on; with no variant below the
constant it is inconclusive. Finished runs are reused.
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

SIZE = (128, 96)
VARIANTS = {
    "backward + consistency": [],
    "no backward sequence": ["ablation.backward_sequence=false"],
    "forward only": ["ablation.backward_sequence=false", "ablation.cross_sequence=false"],
}


def log(msg: str) -> None:
    print(f"[{time.strftime('%H:%M:%S')}] {msg}", flush=True)


def frames(per_image: list[dict]) -> dict:
    """The per-frame part of one run's evaluation that the reading needs: abs rel, the best constant's
    abs rel and the sequence of every test frame (``evaluate(..., details=True)``)."""
    return {"abs_rel": [r["abs_rel"] for r in per_image], "constant": [r["constant_abs_rel"] for r in per_image],
            "sequence": [r["sequence"] for r in per_image]}


def reading(per_frame: dict[str, dict[int, dict]], n_boot: int = 4000) -> list[str]:
    """The reading from each variant's per-frame results (``per_frame``: variant → seed → ``frames(...)``):
    every variant against the best constant on the same frames, then against everything on (pairs
    matched by seed); inconclusive when no variant learned (``reading.woodscape``)."""
    def run(name: str, seed: int) -> S.Run:
        f = per_frame[name][seed]
        return S.Run(f["abs_rel"], f["sequence"], seed)

    constant = {name: S.paired_difference([S.Pair(f["constant"], f["abs_rel"], f["sequence"], seed)
                                           for seed, f in sorted(by_seed.items())], n_boot)
                for name, by_seed in per_frame.items()}
    full = [run(FULL, s) for s in sorted(per_frame[FULL])]
    versus = {name: S.paired_difference(S.pair_runs(full, [run(name, s) for s in sorted(by_seed)]), n_boot)
              for name, by_seed in per_frame.items() if name != FULL}
    return R.woodscape(constant, versus, FULL)


FULL = "backward + consistency"


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--steps", type=int, default=600)
    ap.add_argument("--seeds", default="0,1", help="comma-separated training seeds")
    ap.add_argument("--out", type=Path, default=ROOT / "experiments" / "runs" / "woodscape_pairs")
    ap.add_argument("--docs", type=Path, default=ROOT / "docs" / "woodscape_pairs.md")
    a = ap.parse_args()
    seeds = [int(x) for x in a.seeds.split(",")]
    import resource

    import torch

    torch.set_num_threads(1)
    from urdn_cli.data.synthetic.writer import SynthOptions, synthesize
    from urdn_cli.evaluate.pipeline import evaluate
    from urdn_cli.train.config import build
    from urdn_cli.train.trainer import Trainer
    from urdn_cli.train.training_data import open_training_data

    data = a.out / "data"
    if not (data / "splits").is_dir():
        log(f"synthesising the release (4 cameras, pairs) at {SIZE[0]}x{SIZE[1]} → {data}")
        synthesize(SynthOptions(out=data, camera="woodscape_fv", layout="woodscape_release", size=SIZE,
                                sequences=4, frames=8, seed=0, lidar_azimuth_step=0.5))
    results: dict[str, dict[int, dict]] = {}
    per_frame: dict[str, dict[int, dict]] = {}
    cpu: dict[str, float] = {}
    for seed in seeds:
        for name, sets in VARIANTS.items():
            run = a.out / f"{name.replace(' ', '_').replace('+', 'and')}-{a.steps}-s{seed}"
            cfg = build("tiny", {}, None, [f"data.size={SIZE[0]}x{SIZE[1]}", f"optim.max_steps={a.steps}",
                                           f"run.seed={seed}", "optim.batch_size=2", "optim.lr=2e-3",
                                           "run.sample_every=100000", "run.validate=false",
                                           f"data.luts={a.out / 'luts'}", *sets], {"data": {"root": str(data)}})
            spent = run / "cpu_seconds.txt"
            if not spent.is_file():
                # an interrupted run (a checkpoint, no CPU total) resumes from its last checkpoint, and
                # its CPU time then counts this process only: marked so in the doc
                partial = RunFolder(run).last.is_file()
                log(f"training '{name}' seed {seed} for {a.steps} steps" + (" (resumed)" if partial else ""))
                t0 = resource.getrusage(resource.RUSAGE_SELF)
                Trainer(cfg, run, open_training_data(cfg), resume=partial).run()
                t1 = resource.getrusage(resource.RUSAGE_SELF)
                write_text_atomic(spent, f"{t1.ru_utime + t1.ru_stime - t0.ru_utime - t0.ru_stime:.1f}"
                                  + (" resumed\n" if partial else "\n"))
            took = spent.read_text().split()
            resumed = " (resumed; since the resume)" if took[1:] == ["resumed"] else ""
            cpu[f"{name} s{seed}{resumed}"] = float(took[0])
            ev = evaluate(data, split="eigen", checkpoint=RunFolder(run).last, details=True)
            rep = ev.report
            results.setdefault(name, {})[seed] = rep
            per_frame.setdefault(name, {})[seed] = frames(ev.per_image)
            log(f"{name} seed {seed}: abs_rel {rep['metrics']['abs_rel']:.3f} "
                f"(best constant {rep['best_constant']['abs_rel']:.3f})")
    write_text_atomic(a.out / "results.json", json.dumps({"results": results, "per_frame": per_frame,
                                                          "cpu_seconds": cpu},
                                                         indent=2, default=str) + "\n")
    first = next(iter(results.values()))[seeds[0]]
    cams = list(first["by_calibration"])
    constant = first["best_constant"]["abs_rel"]
    rows = ["| run | " + " | ".join(cams) + " | all | " + " | ".join(f"all, seed {s}" for s in seeds) + " |",
            "| --- | " + " | ".join("---" for _ in cams) + " | --- | " + " | ".join("---" for _ in seeds) + " |"]
    alls: dict[str, list[float]] = {}
    for name, by_seed in results.items():
        reps = [by_seed[s] for s in seeds]
        alls[name] = [r["metrics"]["abs_rel"] for r in reps]
        per_cam = [sum(r["by_calibration"][c]["metrics"]["abs_rel"] for r in reps) / len(reps) for c in cams]
        rows.append(f"| {name} | " + " | ".join(f"{v:.3f}" for v in per_cam)
                    + f" | {sum(alls[name]) / len(seeds):.3f} | " + " | ".join(f"{v:.3f}" for v in alls[name]) + " |")
    n = first["n_images"]
    write_text_atomic(a.docs, "\n".join([
        "# WoodScape (previous, current) pairs: backward sequence and consistency with two frames",
        "",
        f"Generated by `python experiments/woodscape_pairs.py --steps {a.steps} --seeds {a.seeds}` (one torch "
        f"thread). A synthetic release at {SIZE[0]}×{SIZE[1]} (`urdn synth --layout woodscape_release`: FV, "
        "MVL, MVR, RV; pairs only; 2 training sequences × 8 ids × 4 cameras, a validation and a held-out "
        "test sequence), "
        f"three `tiny` runs of {a.steps} steps per seed (batch 2, peak lr 2e-3), each evaluated on the held-out "
        f"sequence ({n} images; distance along the ray, 40 m cap, no median scaling). abs_rel per camera "
        f"(mean over seeds {a.seeds}), overall, and overall for each seed. Best constant (all): {constant:.3f}.",
        "",
        *rows,
        "",
        "Reading (paired bootstrap of the per-frame abs rel, blocks by sequence, seeds resampled: "
        "`experiments/stats.py`; a difference counts only where its 95 % interval excludes zero):",
        "",
        *reading(per_frame),
        "",
        f"CPU time of the runs: {sum(cpu.values()) / 60:.0f} min of one core ("
        + ", ".join(f"{k} {v:.0f} s" for k, v in cpu.items()) + ").",
        "",
    ]))
    log(f"wrote {a.docs}")


if __name__ == "__main__":
    main()
