"""Reproduce the paper's claims in miniature on synthetic data and regenerate ``docs/results.md``.

    python experiments/reproduce.py [--minutes-per-run 4] [--seeds 0,1] [--out experiments/runs]

1. Table 1 analogue: training on raw distorted frames (brown_conrady) vs on their rectified
   pinhole counterpart vs on a 190° fisheye (polynomial), each evaluated against its own LiDAR;
   and the share of the raw field of view that rectification crops away.
2. Table 2 analogue: the ablation ladder on raw frames (full; no backward sequence; no
   super-resolution; no cross-sequence consistency).
3. Deployment: the raw and the rectified models evaluated on frames rendered with the focal length
   perturbed by ±2 % and ±5 %; the raw model sees the raw frames, the rectified model sees them
   rectified with the nominal calibration (as a deployed rectifying pipeline would).

Every run of one camera trains for the same number of steps with the same training seeds (the step
count is measured once so that one run fits ``--minutes-per-run`` on this machine); the data are
rendered once, with ``--seed``. Each table gives the mean over the seeds and every seed's abs_rel,
and the reading compares differences with the seed-to-seed spread. All numbers are written with
their seeds and budget.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from urdn_cli import demo  # noqa: E402
from urdn_cli.evaluate.metrics import METRICS, compute_errors, mean_errors  # noqa: E402
from urdn_cli.fsutil import write_text_atomic  # noqa: E402

KITTI_RENDER = (384, 128)
FISHEYE_RENDER = (256, 192)
PERTURB = (-0.05, -0.02, 0.0, 0.02, 0.05)
ABLATIONS = {
    "full": [],
    "no backward sequence": ["ablation.backward_sequence=false"],
    "no super-resolution": ["ablation.super_resolution=false"],
    "no cross-sequence consistency": ["ablation.cross_sequence=false"],
}


def log(msg: str) -> None:
    print(f"[{time.strftime('%H:%M:%S')}] {msg}", flush=True)


def train(name: str, data: Path, out: Path, steps: int, seed: int, sets: list[str]) -> tuple[Path, dict]:
    """Train the tiny preset (auto size) for ``steps`` steps; reuse a finished run."""
    from urdn_cli.train.config import build
    from urdn_cli.train.trainer import Trainer, open_training_data

    run_dir = out / "train" / f"seed{seed}" / name.replace(" ", "_")  # beside, not inside, the dataset folders
    done = run_dir / "summary.json"
    if done.exists():
        return run_dir / "checkpoints" / "last.pt", json.loads(done.read_text())
    cfg = build("tiny", {}, None, [f"optim.max_steps={steps}", f"run.seed={seed}", "run.sample_every=100000",
                                   f"data.luts={out / 'luts'}", *sets], {"data": {"root": str(data)}})
    td = open_training_data(cfg)
    resume = (run_dir / "checkpoints" / "last.pt").exists()
    t0 = time.perf_counter()
    summary = Trainer(cfg, run_dir, td, resume=resume).run()
    summary["seconds"] = time.perf_counter() - t0
    write_text_atomic(done, json.dumps(summary, default=str))  # its presence marks the run finished
    return Path(summary["checkpoint"]), summary


def _train_job(args: tuple) -> tuple[Path, dict]:
    name, data, out, steps, seed, sets, threads = args
    import torch

    torch.set_num_threads(threads)
    t = time.perf_counter()
    res = train(name, data, out, steps, seed, sets)
    log(f"  {name}: {res[1]['steps']} steps in {time.perf_counter() - t:.0f} s")
    return res


def run_all(plan: list[tuple], out: Path, seeds: list[int], jobs: int, threads: int) -> dict[str, dict[int, tuple]]:
    """Train every (name, data, steps, sets) of ``plan`` with every seed, ``jobs`` processes at a time.

    Returns ``{name: {seed: (checkpoint, summary)}}``; finished runs are reused.
    """
    args = [(n, d, out, st, seed, sets, threads) for seed in seeds for n, d, st, sets in plan]
    if jobs <= 1:
        done = [_train_job(x) for x in args]
    else:
        import multiprocessing as mp

        with mp.get_context("spawn").Pool(jobs) as pool:
            done = pool.map(_train_job, args, chunksize=1)
    runs: dict[str, dict[int, tuple]] = {}
    for x, res in zip(args, done, strict=True):
        runs.setdefault(x[0], {})[x[4]] = res
    return runs


def per_seed(runs: dict[str, dict[int, tuple]], name: str, data: Path, camera: str) -> list[dict]:
    """Evaluation reports of run ``name``, one per seed (in seed order)."""
    return [evaluate(data, ck, camera) for _s, (ck, _summary) in sorted(runs[name].items())]


def mean_metrics(reports: list[dict]) -> dict[str, float]:
    """Each metric averaged over the seeds' reports."""
    return mean_errors([r["metrics"] for r in reports])


def abs_rels(reports: list[dict]) -> list[float]:
    return [float(r["metrics"]["abs_rel"]) for r in reports]


def evaluate(data: Path, ckpt: Path, camera: str) -> dict:
    from urdn_cli.evaluate.pipeline import evaluate as ev

    return ev(data, split="eigen", checkpoint=ckpt, gt="velodyne", camera=camera).report


def probe_steps(data: Path, out: Path, seconds: float, seed: int) -> int:
    from urdn_cli.train.config import auto_size

    cam = native_camera(data)
    size = auto_size("tiny", cam.width, cam.height)
    steps, per = demo.steps_for_budget(data, size, seconds, out / ".probe", seed)
    log(f"  {per:.2f} s/step at {size[0]}x{size[1]} -> {steps} steps per run")
    return steps


def native_camera(data: Path):
    """The dataset's raw camera at its rendered size."""
    from urdn_cli.calib import read_camera
    from urdn_cli.data import detect_layout

    if detect_layout(data) == "kitti":
        return read_camera(next(data.glob("*/calib_cam_to_cam.txt")), camera="02")
    return read_camera(next((data / "calibration_data" / "calibration").glob("*.json")))


# ------------------------------------------------------------------ field of view
def fov_rows(kitti: Path, fisheye: Path) -> list[tuple[str, float]]:
    """Share of each raw camera's field of view that rectification crops away."""
    from urdn_cli.calib import read_camera
    from urdn_cli.cameras import create
    from urdn_cli.data.synthetic import presets as P
    from urdn_cli.rectify import fov_share_kept, rotation_between

    raw = P.kitti_raw_camera()
    rect = P.kitti_rect_camera()
    rows = [("KITTI camera 02, raw 1392x512 → KITTI's rectified 1242x375",
             1 - fov_share_kept(raw, rect, rotation_between(raw, rect)))]
    calib = next(kitti.glob("*/calib_cam_to_cam.txt"))
    sraw, srect = read_camera(calib, camera="02"), read_camera(calib, camera="02", rectified=True)
    rows.append((f"synthetic KITTI raw {sraw.width}x{sraw.height} → rectified {srect.width}x{srect.height}",
                 1 - fov_share_kept(sraw, srect, rotation_between(sraw, srect))))
    fe = P.woodscape_camera()
    k1 = fe.params["k1"]
    pin = create("rectilinear", fe.width, fe.height, fx=k1, fy=k1 * fe.params["aspect_ratio"],
                 cx=fe.params["cx"], cy=fe.params["cy"])
    rows.append(("WoodScape FV 1280x966 → pinhole of the same size and centre focal length",
                 1 - fov_share_kept(fe, pin)))
    del fisheye
    return rows


# ------------------------------------------------------------------ deployment
def deployment(nominal: Path, out: Path, pairs: list[tuple[Path, Path]], seed: int, frames: int) -> list[dict]:
    """Evaluate (raw, rectified) model pairs, one per training seed, on frames rendered with a perturbed
    focal length (dense ground truth). Each row holds the mean over the pairs and every pair's abs_rel."""
    import cv2
    import torch

    from urdn_cli import data as D
    from urdn_cli.calib import read_camera
    from urdn_cli.data.synthetic import presets as P
    from urdn_cli.data.synthetic.writer import SynthOptions, synthesize
    from urdn_cli.evaluate.pipeline import images_to_batch, read_image
    from urdn_cli.nets import load_predictor
    from urdn_cli.rectify import remap_grid, rotation_between

    calib = next(nominal.glob("*/calib_cam_to_cam.txt"))
    nom_raw = read_camera(calib, camera="02")
    nom_rect = read_camera(calib, camera="02", rectified=True)
    R = rotation_between(nom_raw, nom_rect)
    grid, gvalid = remap_grid(nom_raw, nom_rect, R)
    models = [(load_predictor(a), load_predictor(b)) for a, b in pairs]
    rows = []
    for d in PERTURB:
        folder = out / f"deploy_{d:+.2f}"
        if not (folder / "splits").is_dir():
            base = P.kitti_raw_camera()
            cam = base.with_params(fx=base.params["fx"] * (1 + d), fy=base.params["fy"] * (1 + d))
            f = out / f"deploy_{d:+.2f}.yaml"
            f.write_text(cam.to_yaml())
            synthesize(SynthOptions(out=folder, camera=str(f), size=KITTI_RENDER, sequences=1, frames=frames,
                                    seed=seed + 1000, lidar_azimuth_step=0.72))
        true_raw = read_camera(next(folder.glob("*/calib_cam_to_cam.txt")), camera="02")
        true_rays, _ = true_raw.unproject(true_raw.pixel_grid())
        lines = D.read_split(D.split_path(folder, "eigen", "test"))
        per_a: list[list[dict]] = [[] for _ in models]
        per_b: list[list[dict]] = [[] for _ in models]
        for line in lines:
            fp = D.frame_paths(folder, line, raw=True)
            img = read_image(fp.image)
            gt_depth = np.load(fp.dense_depth)
            gt_dist = np.load(fp.dense_distance)
            m = (gt_depth > 1e-3) & (gt_depth < 80)
            # rectified pipeline: resample with the nominal calibration, predict, compare with the true
            # z-depth (in the nominal rectified frame) of the point that each rectified pixel really sees
            rimg = cv2.remap(img, grid[..., 0], grid[..., 1], cv2.INTER_LINEAR, borderMode=cv2.BORDER_CONSTANT)
            q = np.rint(grid).astype(int)
            qu = np.clip(q[..., 0], 0, true_raw.width - 1)
            qv = np.clip(q[..., 1], 0, true_raw.height - 1)
            X = gt_dist[qv, qu][..., None] * true_rays[qv, qu]
            z = X @ R[2]
            mb = gvalid & (gt_dist[qv, qu] > 0) & (z > 1e-3) & (z < 80)
            for i, (raw_model, rect_model) in enumerate(models):
                with torch.no_grad():
                    pa = raw_model(images_to_batch([img], raw_model.size))[0, 0].numpy()
                    pb = rect_model(images_to_batch([rimg], rect_model.size))[0, 0].numpy()
                pa = cv2.resize(pa, (gt_depth.shape[1], gt_depth.shape[0]), interpolation=cv2.INTER_LINEAR)
                pb = cv2.resize(pb, (nom_rect.width, nom_rect.height), interpolation=cv2.INTER_LINEAR)
                per_a[i].append(compute_errors(gt_depth[m], np.clip(pa[m], 1e-3, 80)))
                per_b[i].append(compute_errors(z[mb], np.clip(pb[mb], 1e-3, 80)))
        ra = [mean_errors(x) for x in per_a]
        rb = [mean_errors(x) for x in per_b]
        rows.append({"focal": d, "n": len(lines),
                     "raw": mean_errors(ra), "rectified": mean_errors(rb),
                     "raw_seeds": [r["abs_rel"] for r in ra], "rectified_seeds": [r["abs_rel"] for r in rb]})
        log(f"  focal {d:+.0%}: raw abs_rel {rows[-1]['raw']['abs_rel']:.3f}, "
            f"rectified-by-nominal abs_rel {rows[-1]['rectified']['abs_rel']:.3f}")
    return rows


# ------------------------------------------------------------------ report
def fmt_row(label: str, reports: list[dict]) -> str:
    """Mean metrics over the seeds, then every seed's abs_rel."""
    m = mean_metrics(reports)
    return (f"| {label} | " + " | ".join(f"{m[k]:.3f}" for k in METRICS) + " | "
            + " / ".join(f"{v:.3f}" for v in abs_rels(reports)) + " |")


def plots(docs: Path, table1: dict, table2: dict, deploy: list[dict]) -> dict[str, str]:
    """``results_tables.png`` (mean abs_rel per run, every seed as a dot) and ``results_deployment.png``."""
    import matplotlib

    matplotlib.use("Agg")
    import textwrap

    import matplotlib.pyplot as plt

    out = {}
    # one above the other, sharing the abs_rel axis: the run names are long, so they get the width
    fig, axes = plt.subplots(2, 1, figsize=(9, 6.4), sharex=True,
                             gridspec_kw={"height_ratios": [len(table1), len(table2)]})
    for ax, (title, tab) in zip(axes, (("Table 1 analogue", table1), ("Table 2 analogue (raw KITTI-like)", table2)),
                                strict=True):
        names = list(tab)
        ax.barh([textwrap.fill(n, 48) for n in names], [mean_metrics(tab[n])["abs_rel"] for n in names],
                color="tab:blue", alpha=0.7)
        for y, n in enumerate(names):
            v = abs_rels(tab[n])
            ax.plot(v, [y] * len(v), "k.", ms=6)
        ax.set_title(title)
        ax.invert_yaxis()
        ax.grid(axis="x", alpha=0.3)
    axes[-1].set_xlabel("abs rel against LiDAR (lower is better); bars: seed mean, dots: each seed")
    fig.tight_layout()
    fig.savefig(docs / "results_tables.png", dpi=110)
    plt.close(fig)
    out["tables"] = "results_tables.png"
    fig, ax = plt.subplots(figsize=(6, 3.6))
    f = [100 * r["focal"] for r in deploy]
    for key, style, label in (("raw", "o-", "raw model on raw frames"),
                              ("rectified", "s--", "rectified model, nominal rectification")):
        line, = ax.plot(f, [r[key]["abs_rel"] for r in deploy], style, label=label)
        lo = [min(r[f"{key}_seeds"]) for r in deploy]
        hi = [max(r[f"{key}_seeds"]) for r in deploy]
        ax.fill_between(f, lo, hi, color=line.get_color(), alpha=0.15)
    ax.set_xlabel("focal length perturbation (%)")
    ax.set_ylabel("abs rel (band: seeds)")
    ax.grid(alpha=0.3)
    ax.legend()
    fig.tight_layout()
    fig.savefig(docs / "results_deployment.png", dpi=110)
    plt.close(fig)
    out["deployment"] = "results_deployment.png"
    return out


def parse_seeds(text: str) -> list[int]:
    """``"0,1,2"`` -> ``[0, 1, 2]`` (sorted, no repeats)."""
    try:
        seeds = sorted({int(v) for v in text.split(",") if v.strip()})
    except ValueError:
        raise SystemExit(f"error: --seeds expects comma-separated integers, got {text!r}") from None
    if not seeds:
        raise SystemExit("error: --seeds names no seed")
    return seeds


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", type=Path, default=ROOT / "experiments" / "runs")
    ap.add_argument("--docs", type=Path, default=ROOT / "docs")
    ap.add_argument("--minutes-per-run", type=float, default=4.0)
    ap.add_argument("--seed", type=int, default=0, help="seed of the synthetic data")
    ap.add_argument("--seeds", default="0", help="comma-separated training seeds; every run trains once per seed")
    ap.add_argument("--sequences", type=int, default=5)
    ap.add_argument("--frames", type=int, default=30)
    ap.add_argument("--skip-ablations", action="store_true")
    ap.add_argument("--steps", type=int, default=0, help="steps per run (0: measure what fits --minutes-per-run)")
    ap.add_argument("--runs", default="", help="comma-separated subset of runs (raw and rectified always run)")
    ap.add_argument("--jobs", type=int, default=2, help="training runs in parallel (one process each)")
    ap.add_argument("--threads", type=int, default=1, help="torch threads per training process")
    a = ap.parse_args()
    seeds = parse_seeds(a.seeds)
    out, docs = a.out, a.docs
    out.mkdir(parents=True, exist_ok=True)
    docs.mkdir(parents=True, exist_ok=True)
    t_start = time.perf_counter()

    log("synthesising the KITTI-like and fisheye datasets")
    kitti = demo.synth_dataset(out / "kitti", "kitti", KITTI_RENDER, a.sequences, a.frames, a.seed)
    fisheye = demo.synth_dataset(out / "fisheye", "woodscape_fv", FISHEYE_RENDER, a.sequences, a.frames, a.seed)
    budget = 60 * a.minutes_per_run
    import torch

    torch.set_num_threads(a.threads)
    if a.steps:
        k_steps = f_steps = a.steps
    else:
        log("measuring training speed")
        k_steps = probe_steps(kitti, out, budget, a.seed)
        f_steps = probe_steps(fisheye, out, budget, a.seed)

    plan = [("raw", kitti, k_steps, []), ("rectified", kitti, k_steps, ["data.raw=false"]),
            ("fisheye", fisheye, f_steps, ["loss.resolution=full"]),
            ("fisheye native", fisheye, f_steps, ["loss.resolution=native"])]
    if not a.skip_ablations:
        plan += [(name, kitti, k_steps, sets) for name, sets in ABLATIONS.items() if name != "full"]
    if a.runs:
        keep = {r.strip() for r in a.runs.split(",")} | {"raw", "rectified"}
        plan = [p for p in plan if p[0] in keep]
    log(f"training {len(plan)} runs × {len(seeds)} seed(s), {a.jobs} at a time, {a.threads} thread(s) each")
    runs = run_all(plan, out, seeds, a.jobs, a.threads)
    table1 = {
        "raw distorted (brown_conrady), eval raw": per_seed(runs, "raw", kitti, "raw"),
        "rectified pinhole (rectilinear), eval rectified": per_seed(runs, "rectified", kitti, "rectified"),
    }
    if "fisheye" in runs:
        table1[FISHEYE_FULL] = per_seed(runs, "fisheye", fisheye, "raw")
    if "fisheye native" in runs:
        table1[FISHEYE_NATIVE] = per_seed(runs, "fisheye native", fisheye, "raw")
    table2 = {"full": table1["raw distorted (brown_conrady), eval raw"]}
    for name in ABLATIONS:
        if name in runs:
            table2[name] = per_seed(runs, name, kitti, "raw")
    log("deployment: perturbed focal length")
    pairs = [(runs["raw"][s][0], runs["rectified"][s][0]) for s in seeds]
    deploy = deployment(kitti, out, pairs, a.seed, a.frames)
    fov = fov_rows(kitti, fisheye)
    pngs = plots(docs, table1, table2, deploy)
    write_results(docs, a, seeds, table1, table2, deploy, fov, runs, k_steps, f_steps, pngs,
                  time.perf_counter() - t_start)
    log(f"wrote {docs / 'results.md'}")


FISHEYE_FULL = "190° fisheye (polynomial), full-resolution loss (the paper's), eval raw distance"
FISHEYE_NATIVE = "190° fisheye, each scale's loss at its own size (urdn's default for fisheye)"


def _validation(runs: dict, name: str) -> list[tuple[float, float]]:
    """(validation abs_rel, best-constant abs_rel) of run ``name``, one per seed that has both."""
    out = []
    for _s, (_ck, summary) in sorted(runs.get(name, {}).items()):
        val = summary.get("validation") or {}
        learned = (val.get("metrics") or {}).get("abs_rel")
        const = (val.get("best_constant") or {}).get("abs_rel")
        if learned is not None and const is not None:
            out.append((float(learned), float(const)))
    return out


def _vals(pairs: list[tuple[float, float]]) -> str:
    return ", ".join(f"{a:.3f} against {c:.3f}" for a, c in pairs)


def _learned(pairs: list[tuple[float, float]]) -> bool:
    return bool(pairs) and all(a < 0.8 * c for a, c in pairs)


def reading(table1: dict, table2: dict, deploy: list[dict], runs: dict, seeds: list[int]) -> list[str]:
    """Plain statements drawn from the numbers (regenerated with them)."""
    n = len(seeds)
    per = "per seed" if n > 1 else "seed"
    out = []
    val = _validation(runs, "raw")
    if val:
        out.append(f"- Learning: the raw KITTI-like run's validation abs_rel against the best constant depth (dense "
                   f"ground truth, no median scaling), {per} {', '.join(map(str, seeds))}: {_vals(val)}"
                   + (" — it has learned geometry." if _learned(val) else
                      " — at this budget it has not beaten a constant for every seed; the comparisons below are "
                      "not meaningful until it does."))
    raw_r, rect_r = table1["raw distorted (brown_conrady), eval raw"], table1[
        "rectified pinhole (rectilinear), eval rectified"]
    raw, rect = mean_metrics(raw_r)["abs_rel"], mean_metrics(rect_r)["abs_rel"]
    rel = (raw - rect) / rect
    verdict = ("matches" if abs(rel) <= 0.10 else "is better than" if rel < 0 else "is worse than")
    wins = sum(a <= b for a, b in zip(abs_rels(raw_r), abs_rels(rect_r), strict=True))
    out.append(f"- Raw vs rectified: training on raw distorted frames gives abs_rel {raw:.3f}, training on the "
               f"rectified frames {rect:.3f} ({rel:+.0%}; mean of {n} seed(s), raw at or below rectified for {wins} "
               f"of {n}): raw {verdict} rectified here (the paper's claim: raw matches rectified). The two are "
               "scored on different images (raw 384×128 with its full field of view, rectified 343×94 after the "
               "crop), as in the paper.")
    if FISHEYE_FULL in table1:
        fish = mean_metrics(table1[FISHEYE_FULL])["abs_rel"]
        fval = _validation(runs, "fisheye")
        line = f"- The 190° fisheye run (distance along the ray, 40 m cap) reaches abs_rel {fish:.3f} against LiDAR"
        if fval:
            line += (f"; on validation {_vals(fval)} for the best constant distance"
                     + (" — it has learned geometry." if _learned(fval) else
                        " — with the paper's full-resolution loss not every seed beats the constant clearly "
                        "(by 20 % on validation) at this budget. "
                        "Why: the road within 2 m fills half the frame, and at full resolution the photometric loss "
                        "gives no gradient towards it from a far start (`docs/fisheye_basin.md`, "
                        "`python experiments/fisheye_basin.py`)."))
        out.append(line + ("" if line.endswith(".") else "."))
    if FISHEYE_NATIVE in table1:
        nat = mean_metrics(table1[FISHEYE_NATIVE])["abs_rel"]
        nval = _validation(runs, "fisheye native")
        out.append("- The same fisheye run with each scale's loss computed at its own size (`loss.resolution=native`, "
                   "Monodepth's way rather than Monodepth2's; `auto`, the default, picks it for fisheye models) "
                   f"reaches abs_rel {nat:.3f} against LiDAR; on validation {_vals(nval)} for the best constant"
                   + (" — it learns: the wider basin of the coarse scales reaches the near field."
                      if _learned(nval) else
                      " — not every seed beats the constant clearly (by 20 % on validation) either."))
    if FISHEYE_FULL not in table1 and FISHEYE_NATIVE not in table1:
        out.append("- The 190° fisheye runs were not part of this pass (`--runs`, `--skip-ablations`).")
    full_r = table2.get("full")
    full_v = abs_rels(full_r) if full_r else []
    spread = max(full_v) - min(full_v) if len(full_v) > 1 else None
    for k, v in table2.items():
        if k == "full" or not full_v:
            continue
        d = mean_metrics(v)["abs_rel"] - float(np.mean(full_v))
        head = f"- Ablation, {k}: abs_rel {mean_metrics(v)['abs_rel']:.3f} ({d:+.3f} vs full"
        if spread is None:
            out.append(head + "; one seed) — " + (
                "worse, as the paper reports, but one seed cannot tell this from run-to-run noise." if d > 0 else
                "not worse at this budget, unlike the paper; with one seed this may be run-to-run noise."))
        elif abs(d) <= spread:
            out.append(head + f"; the full model alone spans {min(full_v):.3f}–{max(full_v):.3f} over its {n} seeds) "
                       "— within the seed-to-seed spread: no measurable effect at this budget. In the paper these "
                       "terms gain a few percent of abs_rel; super-resolution acts on checkerboard artefacts that "
                       "tiny 192×64 maps barely show.")
        else:
            out.append(head + f"; beyond the full model's seed spread of {spread:.3f}) — "
                       + ("worse, as the paper reports." if d > 0 else "better than the full model, unlike the "
                          "paper."))
    if deploy:
        ra = [r["raw"]["abs_rel"] for r in deploy]
        rb = [r["rectified"]["abs_rel"] for r in deploy]
        out.append(f"- Deployment: across ±5 % focal error the raw model's abs_rel spans "
                   f"{min(ra):.3f}–{max(ra):.3f} (range {max(ra) - min(ra):.3f}); the rectify-by-nominal pipeline "
                   f"spans {min(rb):.3f}–{max(rb):.3f} "
                   f"(range {max(rb) - min(rb):.3f}); means over {n} seed(s). A focal error scales the image about its "
                   "centre, so both pipelines see a zoomed scene; rectifying with a wrong calibration adds a wrong "
                   "undistortion on top.")
    steps = sorted({s["steps"] for by_seed in runs.values() for _ck, s in by_seed.values()})
    out.append(f"- Budgets are tiny ({'/'.join(map(str, steps))} steps per run, {n} seed(s)): rerun with more "
               "`--steps` and `--seeds` before drawing conclusions from differences of a few percent.")
    return out


def _docs_flag(docs: Path) -> str:
    """`` --docs DIR`` for the regenerate line (relative to the repository where inside it), or nothing for
    the default."""
    docs = docs.resolve()
    if docs == (ROOT / "docs").resolve():
        return ""
    try:
        return f" --docs {docs.relative_to(ROOT.resolve())}"
    except ValueError:
        return f" --docs {docs}"


def write_results(docs, a, seeds, table1, table2, deploy, fov, runs, k_steps, f_steps, pngs, seconds) -> None:
    tag = ",".join(map(str, seeds))
    head = ("| run | " + " | ".join(METRICS) + f" | abs_rel, seed {tag} |\n| --- |"
            + " --- |" * (len(METRICS) + 1))
    L = ["# Results: the paper's claims in miniature", "",
         "Regenerate with `python experiments/reproduce.py "
         + (f"--steps {a.steps}" if a.steps else f"--minutes-per-run {a.minutes_per_run:g}")
         + f" --seed {a.seed} --seeds {tag}"
         + (f" --runs {a.runs}" if getattr(a, "runs", "") else "")
         + (" --skip-ablations" if getattr(a, "skip_ablations", False) else "")
         + _docs_flag(Path(a.docs)) + "` (this file was written by it).", "",
         f"Setup: synthetic data from `urdn synth` (seed {a.seed}; {a.sequences} sequences × {a.frames} frames, "
         "the last sequence held out for test), the `tiny` preset (ResNet-18, batch 4, Ranger with one-cycle), "
         f"training seeds {tag}; every KITTI-like run trains {k_steps} steps"
         + (f" and every fisheye run {f_steps} steps " if any("fisheye" in k for k in runs) else " ")
         + f"({a.jobs} run(s) at a time, {a.threads} CPU thread(s) each). Metrics: Eigen, "
         "Monodepth2's protocol against the simulated 64-beam LiDAR projected through each run's own camera, "
         "**no median scaling** (scale from odometry); each row is the mean over the seeds, and the last column "
         "gives every seed's abs_rel. Tiny budgets: these numbers show trends, not the "
         "paper's absolute values. Frame rates: 10 Hz KITTI-like, 30 fps fisheye (`urdn synth`'s layout defaults). "
         f"This pass took {seconds / 60:.1f} min (finished runs are reused; each run's training time is under Runs).",
         "",
         "## 1. Raw distorted vs rectified vs fisheye (Table 1 analogue)", "", head]
    L += [fmt_row(k, reps) for k, reps in table1.items()]
    L += ["", "Share of the raw field of view that rectification crops away:", "",
          "| camera | cropped |", "| --- | --- |"]
    L += [f"| {k} | {v:.1%} |" for k, v in fov]
    L += ["", "## 2. Ablation ladder on raw frames (Table 2 analogue)", "", head]
    L += [fmt_row(k, reps) for k, reps in table2.items()]
    L += ["", f"![tables]({pngs['tables']})", "",
          "## 3. Deployment: focal length perturbed, with and without rectification", "",
          "Frames of an unseen scene (seed +1000) rendered with fx, fy scaled by the factor below; dense "
          "ground truth. The raw model sees the raw frames as they are. The rectified model sees them "
          "rectified with the *nominal* calibration and is scored against the true depth of the point each "
          "rectified pixel really shows. Means over the training seeds; the last two columns give every seed.", "",
          "| focal | raw model abs_rel | raw a1 | rectified-by-nominal abs_rel | rectified a1 "
          f"| raw abs_rel, seed {tag} | rectified abs_rel, seed {tag} |",
          "| --- | --- | --- | --- | --- | --- | --- |"]
    for r in deploy:
        L.append(f"| {r['focal']:+.0%} | {r['raw']['abs_rel']:.3f} | {r['raw']['a1']:.3f} | "
                 f"{r['rectified']['abs_rel']:.3f} | {r['rectified']['a1']:.3f} | "
                 + " / ".join(f"{v:.3f}" for v in r["raw_seeds"]) + " | "
                 + " / ".join(f"{v:.3f}" for v in r["rectified_seeds"]) + " |")
    L += ["", f"![deployment]({pngs['deployment']})", "", "## Runs", "",
          "| run | seed | steps | seconds | skipped steps |", "| --- | --- | --- | --- | --- |"]
    for k, by_seed in runs.items():
        for seed, (_ck, s) in sorted(by_seed.items()):
            L.append(f"| {k} | {seed} | {s['steps']} | {s.get('seconds', 0):.0f} | {s.get('skipped_steps', 0)} |")
    L += ["", "## Reading", "", *reading(table1, table2, deploy, runs, seeds), ""]
    write_text_atomic(docs / "results.md", "\n".join(L) + "\n")
    write_text_atomic(docs / "results.json", json.dumps({
        "seeds": seeds, "data_seed": a.seed, "steps": {"kitti": k_steps, "fisheye": f_steps},
        "table1": {k: {"mean": mean_metrics(v), "per_seed": [r["metrics"] for r in v]} for k, v in table1.items()},
        "table2": {k: {"mean": mean_metrics(v), "per_seed": [r["metrics"] for r in v]} for k, v in table2.items()},
        "deployment": deploy, "fov_cropped": fov}, indent=1))


if __name__ == "__main__":
    main()
