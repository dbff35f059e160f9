"""One network for every camera (issue 29): leave one lens family out of a synthetic lens zoo, train on the
others, test zero-shot on the held-out family, and regenerate ``docs/generic_camera.md`` (+ ``.json``, ``.png``).

    python experiments/generic_camera.py [--steps 200] [--seeds 0,1] [--holdout double_sphere]
                                         [--lenses 12] [--size 128x96] [--jobs 2] [--threads 1] [--out OUT]

1. The zoo: ``urdn synth --lens-zoo N --size WxH`` (``data/synthetic/lens_zoo.py``): one world through N
   seeded lenses, six families, each lens its own WoodScape-layout dataset with its own test drives.
2. The held-out camera perturbed, as a deployed unit would differ from its nominal design: each held-out
   lens rendered again (the same world, the same frames) with its focal length ×1.10 and ×0.90, and with
   its principal point moved by +5 % and −5 % of the image's width and height; each perturbed
   calibration is the one the models are given (a camera-conditioned model sees the true camera).
3. Per held-out family and training seed, three runs of the ``tiny`` preset at the zoo's size, equal steps,
   batch and schedule:
   (a) ``model.camera_input=rays`` on every other family (``data.lenses=-FAMILY``), zero-shot on FAMILY;
   (b) the same network and data without camera input (``model.camera_input=none``), run on the held-out
       lens with ``urdn eval --any-camera``;
   (c) ``model.camera_input=rays`` on FAMILY's own lenses alone (``data.lenses=FAMILY``): the upper bound;
   (d) the best constant: each lens's one distance that minimises abs rel on its own test frames (an
       oracle: fitted on the frames it is scored on).
4. ``urdn eval --checkpoint RUN/checkpoints/model.pt --data ZOO/<lens> --split eigen --per-image`` on every
   held-out lens, nominal and perturbed (distance along the ray against the lens's LiDAR).
5. The reading (``read``): the paired hierarchical bootstrap of ``experiments/stats.py`` over the test
   frames, resampled by blocks (one block = one test drive of one held-out lens), combined over seeds:
   (a)−(b), (a)−(c), (a)−(d), every row against the constant, and the issue's goal — zero-shot abs rel
   within 1.2× of (c) and at most 0.8× of (b) — read as the sign of a − 1.2·c and of a − 0.8·b (the ratio's
   interval beside it, by inverting the same bootstrap). A goal whose rows did not learn (not below the
   constant) is "inconclusive".

Runs go ``--jobs`` at a time, one process each (``--threads`` torch threads); each run's folder is named by
its content key (settings, zoo options, code stamp: ``plan.code_stamp``), so a finished run is reused and an
interrupted one resumes from its ``last.pt``. The CPU seconds of every process are recorded. The docs are
written when every run has finished; ``--report-only`` rewrites them from ``OUT/generic_camera.json``.
"""

from __future__ import annotations

import argparse
import csv
import hashlib
import json
import math
import os
import resource
import shutil
import subprocess
import sys
import threading
import time
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent
sys.path.insert(0, str(HERE))
sys.path.insert(0, str(ROOT))

import reading as R  # noqa: E402
import stats as S  # noqa: E402

FORMAT = "urdn-generic-camera/1"
ROWS = ("rays", "blind", "own")
CONSTANT = "constant"
LABELS = {"rays": "(a) camera input (rays), zero-shot", "blind": "(b) no camera input, zero-shot",
          "own": "(c) trained on the held-out family alone", CONSTANT: "(d) best constant"}
SHORT = {"rays": "(a)", "blind": "(b)", "own": "(c)", CONSTANT: "(d)"}
#: condition -> (what changes, amount): focal × (1 + amount); principal point + amount × (W, H)
CONDITIONS = {"nominal": None, "focal +10%": ("focal", 0.10), "focal -10%": ("focal", -0.10),
              "principal point +5%": ("principal", 0.05), "principal point -5%": ("principal", -0.05)}
GOAL_OWN = 1.2
GOAL_BLIND = 0.8
N_BOOT = 4000
SPLIT = "eigen"
#: every row's training settings beside its own: the short-budget schedule of experiments/many_calibrations.py;
#: each scale's loss at its own size (urdn's fisheye default) for every family alike; the output's start at 4 m,
#: near the zoo's LiDAR distances (a held-out fisheye's best constant is about 2.6 m, a narrow lens's farther),
#: not 10 m, from where a few hundred steps barely reach the near field (docs/fisheye_basin.md)
COMMON = ["optim.batch_size=2", "optim.lr=2e-3", "loss.resolution=native", "model.init_depth=4", "run.validate=false",
          "run.sample_every=1000000", "run.checkpoint_every=100", "data.workers=0"]
DONE = "done.json"
READY = ".generic_camera_ready.json"


def log(msg: str) -> None:
    print(f"[{time.strftime('%H:%M:%S')}] {msg}", flush=True)


class Refused(ValueError):
    """Bad input to the script: one line on stderr, exit 2."""


def _self_cpu() -> float:
    s = resource.getrusage(resource.RUSAGE_SELF)
    return s.ru_utime + s.ru_stime


# ------------------------------------------------------------------ options
def parse_seeds(text: str) -> list[int]:
    """``"0,1"`` -> ``[0, 1]``; at least two distinct non-negative seeds (the statistics combine seeds)."""
    try:
        seeds = [int(v) for v in text.split(",") if v.strip()]
    except ValueError:
        raise Refused(f"--seeds expects comma-separated integers, got {text!r}") from None
    if len(set(seeds)) != len(seeds):
        raise Refused(f"--seeds {text}: a seed is repeated (each seed is one training run of every row)")
    if len(seeds) < 2 or min(seeds) < 0:
        raise Refused(f"--seeds {text}: give at least two distinct non-negative seeds")
    return sorted(seeds)


def parse_size(text: str) -> tuple[int, int]:
    try:
        w, h = (int(v) for v in text.lower().split("x"))
    except ValueError:
        raise Refused(f"--size expects WxH, got {text!r}") from None
    if not (32 <= w <= 1024 and 32 <= h <= 1024 and w % 32 == 0 and h % 32 == 0):
        raise Refused(f"--size {text}: width and height must be multiples of 32 in 32..1024")
    return w, h


def parse_conditions(text: str) -> list[str]:
    """A comma-separated subset of ``CONDITIONS`` that holds ``nominal``."""
    conds = [c.strip() for c in text.split(",") if c.strip()]
    bad = [c for c in conds if c not in CONDITIONS]
    if bad or "nominal" not in conds or len(set(conds)) != len(conds):
        raise Refused(f"--conditions {text!r}: name distinct conditions among {', '.join(CONDITIONS)}, nominal "
                      "among them")
    return [c for c in CONDITIONS if c in conds]


def parse_holdout(text: str) -> list[str]:
    from urdn_cli.data.synthetic.lens_zoo import FAMILIES

    fams = [f.strip() for f in text.split(",") if f.strip()]
    bad = [f for f in fams if f not in FAMILIES]
    if not fams or bad or len(set(fams)) != len(fams):
        raise Refused(f"--holdout {text!r}: name distinct lens families among {', '.join(FAMILIES)}")
    return fams


# ------------------------------------------------------------------ data
def zoo_spec(a) -> dict:
    """The zoo's options (its content key's input)."""
    return {"lenses": a.lenses, "size": list(a.size), "seed": a.data_seed, "sequences": a.sequences,
            "frames": a.frames, "test_sequences": a.test_sequences}


def key_of(obj) -> str:
    return hashlib.sha256(json.dumps(obj, sort_keys=True, default=str).encode()).hexdigest()[:16]


def _synth_options(spec: dict, out: Path, camera: str | None = None):
    from urdn_cli.data.synthetic.writer import SynthOptions

    kw = {"camera": camera, "layout": "woodscape", "size": None} if camera else {"size": tuple(spec["size"])}
    return SynthOptions(out=out, seed=spec["seed"], sequences=spec["sequences"], frames=spec["frames"],
                        test_sequences=spec["test_sequences"], threads=1, **kw)


def ensure_zoo(out: Path, spec: dict) -> tuple[Path, float]:
    """``OUT/zoo-<key>``: the lens zoo of ``spec`` (rendered once); and the CPU seconds its rendering took
    (recorded in ``READY`` when it was rendered)."""
    from urdn_cli.data.synthetic.lens_zoo import synthesize_zoo

    folder = out / f"zoo-{key_of(spec)}"
    if (folder / READY).is_file():
        return folder, float(json.loads((folder / READY).read_text()).get("cpu_seconds", 0.0))
    shutil.rmtree(folder, ignore_errors=True)
    log(f"rendering the lens zoo: {spec['lenses']} lenses at {spec['size'][0]}×{spec['size'][1]}, "
        f"{spec['sequences']} drives × {spec['frames']} frames")
    c0 = _self_cpu()
    synthesize_zoo(_synth_options(spec, folder), spec["lenses"])
    cpu = _self_cpu() - c0
    (folder / READY).write_text(json.dumps({**spec, "cpu_seconds": cpu}))
    return folder, cpu


def zoo_lenses(zoo: Path) -> list[dict]:
    """``lenses.json``'s rows (name, family, hfov_deg, model, params, calibration, dataset)."""
    return json.loads((zoo / "lenses.json").read_text())["lenses"]


def perturbed_camera(cam, change: str, amount: float):
    """``cam`` with its focal length × (1 + amount) (``change = "focal"``: fx, fy; a polynomial lens's
    k1..k4, which scale its image radius alike) or its principal point moved by amount × (W, H) px
    (``"principal"``)."""
    p = dict(cam.params)
    if change == "focal":
        keys = [k for k in ("fx", "fy") if k in p] or [k for k in ("k1", "k2", "k3", "k4") if k in p]
        return cam.with_params(**{k: p[k] * (1 + amount) for k in keys})
    if change == "principal":
        return cam.with_params(cx=p["cx"] + amount * cam.width, cy=p["cy"] + amount * cam.height)
    raise ValueError(f"unknown change {change!r}")


def slug(text: str) -> str:
    """A file-name form of a condition: ``"focal +10%"`` -> ``"focal_plus10"`` (signs kept apart)."""
    text = text.replace("+", " plus").replace("-", " minus").replace("%", "")
    return "_".join("".join(c if c.isalnum() else " " for c in text).split())


def ensure_perturbed(out: Path, zoo: Path, spec: dict, lenses: list[dict],
                     conditions: list[str] | None = None) -> tuple[dict, float]:
    """Every held-out lens rendered through each perturbed calibration of ``conditions`` (default: all):
    {condition: {lens: folder}} (the nominal condition is the zoo's own folder); and the CPU seconds
    their rendering took (each recorded in its ``READY``)."""
    from urdn_cli.cameras import Camera
    from urdn_cli.data.synthetic.writer import synthesize

    sets: dict[str, dict[str, Path]] = {"nominal": {ln["name"]: zoo / ln["dataset"] for ln in lenses}}
    cpu = 0.0
    base = out / f"perturbed-{key_of(spec)}"
    for cond, how in CONDITIONS.items():
        if how is None or (conditions is not None and cond not in conditions):
            continue
        sets[cond] = {}
        for ln in lenses:
            folder = base / f"{ln['name']}__{slug(cond)}"
            sets[cond][ln["name"]] = folder
            if (folder / READY).is_file():
                cpu += float(json.loads((folder / READY).read_text()).get("cpu_seconds", 0.0))
                continue
            cam = Camera.from_yaml((zoo / ln["calibration"]).read_text())
            cam = perturbed_camera(cam, *how)
            calib = base / f"{folder.name}.yaml"
            calib.parent.mkdir(parents=True, exist_ok=True)
            calib.write_text(cam.to_yaml())
            shutil.rmtree(folder, ignore_errors=True)
            log(f"rendering {ln['name']} with {cond}")
            c0 = _self_cpu()
            synthesize(_synth_options(spec, folder, camera=str(calib)))
            took = _self_cpu() - c0
            cpu += took
            (folder / READY).write_text(json.dumps({**spec, "condition": cond, "lens": ln["name"],
                                                    "cpu_seconds": took}))
    return sets, cpu


# ------------------------------------------------------------------ runs
def run_settings(row: str, family: str, seed: int, steps: int, size: tuple[int, int]) -> list[str]:
    """The ``--set`` values of one run (``ROWS``)."""
    lenses = f"-{family}" if row in ("rays", "blind") else family
    camera = "none" if row == "blind" else "rays"
    return [f"data.lenses={lenses}", f"model.camera_input={camera}", f"data.size={size[0]}x{size[1]}",
            f"optim.max_steps={steps}", f"run.seed={seed}", *COMMON]


def plan_runs(families: list[str], seeds: list[int], steps: int, spec: dict, stamp: str) -> list[dict]:
    """One job per (held-out family, row, seed), in the order: seeds outer, so every row has a first seed
    before any has a second. ``key``: settings, zoo and code stamp."""
    jobs = []
    for seed in seeds:
        for fam in families:
            for row in ROWS:
                sets = run_settings(row, fam, seed, steps, tuple(spec["size"]))
                key = key_of({"settings": sets, "zoo": spec, "code_stamp": stamp})
                jobs.append({"family": fam, "row": row, "seed": seed, "steps": steps, "settings": sets,
                             "key": key, "name": f"{fam}-{row}-s{seed}-{key}"})
    return jobs


def _wait(cmd: list[str], cwd: Path, env: dict, stdout, stderr) -> tuple[int, float, float]:
    """Run ``cmd``; (exit code, CPU seconds of the process and its waited children, wall seconds)."""
    t0 = time.perf_counter()
    p = subprocess.Popen(cmd, cwd=cwd, env=env, stdout=stdout, stderr=stderr)
    _, status, ru = os.wait4(p.pid, 0)
    p.returncode = os.waitstatus_to_exitcode(status)
    return p.returncode, ru.ru_utime + ru.ru_stime, time.perf_counter() - t0


def _env(threads: int) -> dict:
    env = dict(os.environ)
    env.update(PYTHONPATH=str(ROOT) + os.pathsep + env.get("PYTHONPATH", ""), OMP_NUM_THREADS=str(threads),
               MKL_NUM_THREADS=str(threads), PYTHONHASHSEED="0")
    return env


def checkpoint_of(folder: Path) -> Path:
    ck = folder / "checkpoints"
    return ck / "model.pt" if (ck / "model.pt").is_file() else ck / "last.pt"


def train_job(job: dict, out: Path, zoo: Path, threads: int) -> dict:
    """Train one run (``urdn train`` in its own process), or reuse it when its folder has finished."""
    folder = out / "train" / job["name"]
    done = folder / DONE
    if done.is_file():
        return json.loads(done.read_text())
    resume = (folder / "checkpoints" / "last.pt").is_file()
    prior = json.loads((folder / "cpu.json").read_text()) if resume and (folder / "cpu.json").is_file() else {}
    folder.mkdir(parents=True, exist_ok=True)
    cmd = [sys.executable, "-m", "urdn_cli", "train", "--preset", "tiny", "--data", str(zoo), "--run-dir", str(folder),
           "--quiet", "--json", *(["--resume"] if resume else [])]
    for s in [*job["settings"], f"data.luts={out / 'luts'}"]:
        cmd += ["--set", s]
    with open(folder / "train_stdout.json", "wb") as so, open(folder / "train.log", "ab") as se:
        rc, cpu, wall = _wait(cmd, ROOT, _env(threads), so, se)
    cpu += prior.get("cpu_seconds", 0.0)
    wall += prior.get("wall_seconds", 0.0)
    (folder / "cpu.json").write_text(json.dumps({"cpu_seconds": cpu, "wall_seconds": wall}))
    if rc != 0:
        tail = (folder / "train.log").read_text(errors="replace").strip().splitlines()[-1:] or ["?"]
        raise RuntimeError(f"{job['name']}: urdn train exited {rc}: {tail[0]}")
    summary = json.loads((folder / "train_stdout.json").read_text())
    rec = {**{k: job[k] for k in ("family", "row", "seed", "steps", "key", "name", "settings")},
           "cpu_seconds": cpu, "wall_seconds": wall, "resumed": resume, "output": summary.get("output"),
           "trained_steps": summary.get("steps"), "code_stamp": job["code_stamp"]}
    done.write_text(json.dumps(rec, indent=1))
    return rec


def eval_job(job: dict, out: Path, sets: dict, threads: int, root: Path = ROOT) -> dict:
    """``urdn eval`` of one run on every held-out lens of its family, nominal and perturbed: one process
    (``--eval-worker``) that invokes the command line of the checkout ``root`` for each; per-image CSVs
    under ``RUN/eval/``."""
    folder = out / "train" / job["name"]
    todo = []
    for cond, per_lens in sets.items():
        for lens, data in per_lens.items():
            base = folder / "eval" / f"{lens}__{slug(cond)}"
            if (base.with_suffix(".csv")).is_file() and (base.with_suffix(".json")).is_file():
                continue
            for suffix in (".csv", ".json"):
                base.with_suffix(suffix).unlink(missing_ok=True)
            args = ["eval", "--checkpoint", str(checkpoint_of(folder)), "--data", str(data), "--split", SPLIT,
                    "--per-image", str(base.with_suffix(".csv")), "--report", str(base.with_suffix(".json"))]
            todo.append(args + (["--any-camera"] if job["row"] == "blind" else []))
    cpu = wall = 0.0
    if todo:
        (folder / "eval").mkdir(exist_ok=True)
        spec = folder / "eval" / "jobs.json"
        spec.write_text(json.dumps(todo))
        with open(folder / "eval" / "eval.log", "ab") as se:
            env = {**_env(threads), "PYTHONPATH": str(root)}
            cmd = [sys.executable, str(Path(__file__).resolve()), "--eval-worker", str(spec), str(root)]
            rc, cpu, wall = _wait(cmd, out, env, se, se)
        if rc != 0:
            tail = (folder / "eval" / "eval.log").read_text(errors="replace").strip().splitlines()[-1:] or ["?"]
            raise RuntimeError(f"{job['name']}: urdn eval failed: {tail[0]}")
    prior = json.loads((folder / "eval" / "cpu.json").read_text()) if (folder / "eval" / "cpu.json").is_file() else {}
    total = {"cpu_seconds": prior.get("cpu_seconds", 0.0) + cpu, "wall_seconds": prior.get("wall_seconds", 0.0) + wall}
    (folder / "eval" / "cpu.json").write_text(json.dumps(total))
    return total


def eval_worker(spec: Path, root: Path = ROOT) -> int:
    """Invoke ``urdn eval`` of the checkout ``root`` in this process for each argument list of ``spec``
    (one import of torch for all); exit 1 at the first that fails, with its message."""
    sys.path.insert(0, str(root))
    from typer.testing import CliRunner

    from urdn_cli.cli.main import app

    runner = CliRunner()
    for args in json.loads(Path(spec).read_text()):
        r = runner.invoke(app, args)
        if r.exit_code != 0:
            msg = (r.output or "").strip().splitlines()[-1:] or [repr(r.exception)]
            print(f"urdn {' '.join(args[:1])} --data {args[args.index('--data') + 1]}: {msg[0]}", file=sys.stderr)
            return 1
    return 0


def read_per_image(path: Path) -> list[dict]:
    with open(path, newline="") as f:
        return list(csv.DictReader(f))


def collect(out: Path, jobs: list[dict], lenses: dict[str, list[str]]) -> dict:
    """The per-frame abs rel of every finished run on every test set, the blocks and the constant:
    {family: {"lenses", "lines", "blocks", "constant": {cond: [...]}, "frames": {row: {cond: {seed: [...]}}}}}.
    Frames are ordered by lens (sorted), then as the split lists them; a block is ``<lens>/<sequence>``."""
    res: dict = {}
    for job in jobs:
        folder = out / "train" / job["name"]
        if not (folder / DONE).is_file():
            continue
        fam = res.setdefault(job["family"], {"lenses": lenses[job["family"]], "lines": {}, "blocks": {},
                                             "constant": {}, "frames": {}})
        for cond in CONDITIONS:
            vals, blocks, lines, const = [], [], [], []
            ok = True
            for lens in fam["lenses"]:
                f = folder / "eval" / f"{lens}__{slug(cond)}.csv"
                if not f.is_file():
                    ok = False
                    break
                rows = read_per_image(f)
                vals += [float(r["abs_rel"]) for r in rows]
                const += [float(r["constant_abs_rel"]) for r in rows]
                blocks += [f"{lens}/{r['sequence']}" for r in rows]
                lines += [f"{lens}/{r['line']}" for r in rows]
            if not ok:
                continue
            if cond in fam["blocks"] and (fam["blocks"][cond] != blocks or fam["lines"][cond] != lines):
                raise RuntimeError(f"{job['name']}: {cond} scored on other frames than the other runs")
            fam["blocks"][cond], fam["lines"][cond], fam["constant"][cond] = blocks, lines, const
            fam["frames"].setdefault(job["row"], {}).setdefault(cond, {})[str(job["seed"])] = vals
    return res


# ------------------------------------------------------------------ reading (pure)
def runs_of(fam: dict, row: str, cond: str, scale: float = 1.0) -> list[S.Run]:
    """Row ``row``'s runs on condition ``cond`` (the constant row: one run, seed 0), values × ``scale``."""
    blocks = np.asarray(fam["blocks"][cond])
    if row == CONSTANT:
        return [S.Run(scale * np.asarray(fam["constant"][cond], np.float64), blocks, 0)]
    per_seed = fam["frames"].get(row, {}).get(cond, {})
    return [S.Run(scale * np.asarray(v, np.float64), blocks, int(s)) for s, v in sorted(per_seed.items())]


def has(fam: dict, row: str, cond: str) -> bool:
    return cond in fam["blocks"] and (row == CONSTANT or bool(fam["frames"].get(row, {}).get(cond)))


def level(fam: dict, row: str, cond: str, n_boot: int = N_BOOT) -> S.Difference:
    """The row's mean abs rel with its interval (b − 0 of the hierarchical bootstrap)."""
    return S.versus_constant(runs_of(fam, row, cond), 0.0, n_boot)


def difference(fam: dict, x: str, y: str, cond: str, factor: float = 1.0, n_boot: int = N_BOOT) -> S.Difference:
    """x − factor·y per frame, paired by seed (the constant row pairs with every seed of the other)."""
    if y == CONSTANT:
        return S.versus_constant(runs_of(fam, x, cond), factor * np.asarray(fam["constant"][cond]), n_boot)
    if x == CONSTANT:
        raise ValueError("the constant row goes second")
    return S.paired_difference(S.pair_runs(runs_of(fam, y, cond, factor), runs_of(fam, x, cond)), n_boot)


def change(fam: dict, row: str, cond: str, n_boot: int = N_BOOT) -> S.Difference:
    """The row's abs rel on ``cond`` minus its own on the nominal camera, frame by frame (the same
    world, frames and seed; ValueError when the two conditions list other frames)."""
    if fam["lines"][cond] != fam["lines"]["nominal"]:
        raise ValueError(f"{cond} is scored on other frames than the nominal camera")
    a = {(r.seed): r for r in runs_of(fam, row, "nominal")}
    pairs = [S.Pair(a[r.seed].values, r.values, r.blocks, r.seed) for r in runs_of(fam, row, cond) if r.seed in a]
    return S.paired_difference(pairs, n_boot)


def ratio_interval(fam: dict, x: str, y: str, cond: str, n_boot: int = N_BOOT) -> tuple[float, float]:
    """The interval of mean(x)/mean(y) by inverting the bootstrap of x − r·y (Fieller's construction):
    the r whose interval of x − r·y contains 0. Every r draws the same resamples (rng 0), under which
    x − r·y falls as r grows, so each end is found by bisection. (nan, nan) when y's mean is not positive."""
    if level(fam, y, cond, n_boot).mean <= 0:
        return math.nan, math.nan

    def d(r: float) -> S.Difference:
        return difference(fam, x, y, cond, r, n_boot)

    def root(side: str) -> float:
        lo, hi = 0.0, 1.0
        while getattr(d(hi), side) > 0 and hi < 1e6:
            hi *= 2
        for _ in range(40):
            mid = 0.5 * (lo + hi)
            lo, hi = (mid, hi) if getattr(d(mid), side) > 0 else (lo, mid)
        return 0.5 * (lo + hi)

    return root("lo"), root("hi")


def goal_reading(learned: dict[str, str], d_own: S.Difference | None, d_blind: S.Difference | None) -> dict:
    """The issue's goal from the rows' learned state (``reading.learned``) and the two scaled differences
    a − 1.2·c and a − 0.8·b: each part "reached" (interval below 0), "not reached" (above), "not shown"
    (contains 0) or "inconclusive" (a row it needs did not learn); and the goal as a whole."""
    parts = {}
    for name, d, need in (("own", d_own, ("rays", "own")), ("blind", d_blind, ("rays",))):
        if d is None:
            parts[name] = "not measured"
            continue
        dead = [r for r in need if learned.get(r) != "learned"]
        if dead:
            parts[name] = "inconclusive"
            continue
        parts[name] = {"reproduces": "reached", "contradicts": "not reached",
                       "not distinguishable": "not shown"}[S.verdict(d, "b<a")]
    vals = set(parts.values())
    whole = ("reached" if vals == {"reached"} else "not reached" if "not reached" in vals
             else "inconclusive" if "inconclusive" in vals else "not shown")
    return {**parts, "goal": whole}


def read(fam: dict, n_boot: int = N_BOOT) -> dict:
    """Every number of one held-out family's report, per condition: each row's level and its difference
    from the constant (learned?), (a)−(b), (a)−(c), (a)−(d), the scaled goal differences with the ratios and
    their intervals, the goal reading, and each row's change from nominal."""
    out = {}
    for cond in CONDITIONS:
        if cond not in fam["blocks"]:
            continue
        rows = [r for r in (*ROWS, CONSTANT) if has(fam, r, cond)]
        c: dict = {"levels": {r: level(fam, r, cond, n_boot) for r in rows}, "vs_constant": {}, "vs_rays": {},
                   "learned": {}, "change": {}, "ratio": {}, "scaled": {}}
        for r in ROWS:
            if r in rows:
                c["vs_constant"][r] = difference(fam, r, CONSTANT, cond, n_boot=n_boot)
                c["learned"][r] = R.learned(c["vs_constant"][r])
                if cond != "nominal" and has(fam, r, "nominal"):
                    c["change"][r] = change(fam, r, cond, n_boot)
        if "rays" in rows:
            for y in ("blind", "own"):
                if y in rows:
                    c["vs_rays"][y] = difference(fam, "rays", y, cond, n_boot=n_boot)
                    f = GOAL_OWN if y == "own" else GOAL_BLIND
                    c["scaled"][y] = difference(fam, "rays", y, cond, f, n_boot)
                    c["ratio"][y] = (c["levels"]["rays"].mean / c["levels"][y].mean,
                                     *ratio_interval(fam, "rays", y, cond, n_boot))
        c["goal"] = goal_reading(c["learned"], c["scaled"].get("own"), c["scaled"].get("blind"))
        out[cond] = c
    return out


# ------------------------------------------------------------------ report (pure)
def _f(x: float) -> str:
    return f"{round(x, 3) + 0.0:+.3f}"


def _iv(d: S.Difference) -> str:
    return f"{_f(d.mean)} [{_f(d.lo)}, {_f(d.hi)}]"


def _lv(d: S.Difference) -> str:
    return f"{d.mean:.3f} [{d.lo:.3f}, {d.hi:.3f}]"


GOAL_WORDS = {
    "reached": "reached: the interval lies below the goal's line",
    "not reached": "not reached: the interval lies above the goal's line",
    "not shown": "not shown: the interval contains the goal's line",
    "inconclusive": "inconclusive: a row it compares did not learn (not below the best constant)",
    "not measured": "not measured",
}


def family_section(fam_name: str, fam: dict, rd: dict) -> list[str]:
    """The markdown of one held-out family: the table per condition, the reading of the nominal camera,
    the perturbed cameras."""
    lines = [f"## Held out: {fam_name}", "",
             f"Test lenses: {', '.join(fam['lenses'])}; per condition every lens's test frames, each test drive "
             "of each lens one block of the bootstrap.", "",
             "| condition | " + " | ".join(LABELS[r] for r in (*ROWS, CONSTANT)) + " | (a)−(b) | (a)−(c) | (a)−(d) |",
             "| --- " * 8 + "|"]
    for cond, c in rd.items():
        cells = [(_lv(c["levels"][r]) if r in c["levels"] else "—") for r in (*ROWS, CONSTANT)]
        diffs = [(_iv(c["vs_rays"][y]) if y in c["vs_rays"] else "—") for y in ("blind", "own")]
        diffs.append(_iv(c["vs_constant"]["rays"]) if "rays" in c["vs_constant"] else "—")
        lines.append(f"| {cond} | " + " | ".join(cells + diffs) + " |")
    lines += ["", "Each cell: mean abs rel (distance along the ray, against the lens's LiDAR) over seeds and test "
              "frames, [95 % interval]; differences are paired frame by frame and seed by seed.", ""]
    nom = rd.get("nominal")
    if nom:
        lines += ["### Reading (nominal held-out camera)", ""]
        for r in ROWS:
            if r in nom["vs_constant"]:
                lines.append(R.against_constant(nom["vs_constant"][r], LABELS[r]))
        for y, word in (("blind", "(a) − (b), camera input against none"), ("own", "(a) − (c), zero-shot against "
                                                                                 "the held-out family's own model")):
            if y in nom["vs_rays"]:
                lines.append(f"- {word}: {R.describe(nom['vs_rays'][y])}.")
        lines += ["", *goal_lines(nom), ""]
    pert = [(k, c) for k, c in rd.items() if k != "nominal"]
    if pert:
        lines += ["### The held-out camera perturbed", "",
                  "Each row's abs rel on the perturbed camera minus its own on the nominal one (same world, frames "
                  "and seed; the camera-conditioned rows are given the perturbed calibration):", "",
                  "| condition | " + " | ".join(f"{SHORT[r]} change" for r in ROWS)
                  + " | goal 1.2× (c) | goal 0.8× (b) |",
                  "| --- " * 6 + "|"]
        for cond, c in pert:
            cells = [(_iv(c["change"][r]) if r in c["change"] else "—") for r in ROWS]
            g = c["goal"]
            lines.append(f"| {cond} | " + " | ".join(cells) + f" | {g['own']} | {g['blind']} |")
        lines.append("")
    return lines


def goal_lines(c: dict) -> list[str]:
    out = ["Goal (issue 29): zero-shot abs rel within 1.2× of (c) and at most 0.8× of (b).", ""]
    for y, f, word in (("own", GOAL_OWN, "(c)"), ("blind", GOAL_BLIND, "(b)")):
        if y not in c["scaled"]:
            out.append(f"- {f}× {word}: not measured.")
            continue
        r, lo, hi = c["ratio"][y]
        out.append(f"- (a)/{word} = {r:.2f} (95 % interval {lo:.2f} to {hi:.2f}); a − {f}·{word[1]}: "
                   f"{R.describe(c['scaled'][y])} — {GOAL_WORDS[c['goal'][y]]}.")
    out.append(f"- The goal as a whole: **{c['goal']['goal']}**.")
    dead = [LABELS[r] for r, v in c["learned"].items() if v != "learned"]
    if dead:
        out.append(f"- Not shown to have learned (not below the best constant): {'; '.join(dead)}.")
    return out


def _provenance(res: dict) -> str:
    """Which code trained and which scored: commits and code stamps (``plan.code_stamp``)."""
    train = f"commit `{res['commit']}`, " if res.get("commit") else ""
    text = f"trained by {train}code stamp `{res['code_stamp']}`"
    if res.get("eval_commit") and res.get("eval_commit") != res.get("commit"):
        text += f"; scored by `urdn eval` of commit `{res['eval_commit']}` (code stamp `{res.get('eval_code_stamp')}`)"
    return text


def render(res: dict, readings: dict) -> str:
    """docs/generic_camera.md from the results (``res``: the JSON) and their readings (``read`` per family)."""
    o, cpu = res["options"], res["cpu_seconds"]
    runs = res["runs"]
    lines = ["# One network for every camera: leave one lens family out (issue 29)", "",
             f"Generated by `{res['command']}` ({_provenance(res)}).", "",
             f"Setup: a lens zoo of {o['lenses']} lenses (`urdn synth --lens-zoo {o['lenses']} --size "
             f"{o['size'][0]}x{o['size'][1]}`, data seed {o['data_seed']}: six families, two lenses each, every lens "
             f"its own WoodScape-layout dataset of one static world, {o['sequences']} drives × {o['frames']} frames, "
             f"{o['test_sequences']} test drives). Every run: `tiny` preset at {o['size'][0]}×{o['size'][1]}, "
             f"{o['steps']} steps, `{' '.join(COMMON[:4])}`, seeds {', '.join(map(str, o['seeds']))}. "
             "Ground truth: the distance along the ray at each LiDAR point; no median scaling (scale from the "
             "vehicle's speed). The best constant (d) is fitted on the frames it is scored on (an oracle).", "",
             f"Statistics: `experiments/stats.py`, the paired hierarchical bootstrap ({N_BOOT} draws, 95 %), "
             "test drives as blocks, seeds combined; the goal's ratios are read as the sign of a − 1.2·c and "
             "a − 0.8·b, their intervals by inverting the same bootstrap.", ""]
    for fam, rd in readings.items():
        lines += family_section(fam, res["families"][fam], rd)
    lines += ["## Runs and CPU time", "",
              "| run | held out | seed | steps | trained on | CPU s (train) | CPU s (eval) |", "| --- " * 7 + "|"]
    for r in runs:
        lines.append(f"| {LABELS[r['row']]} | {r['family']} | {r['seed']} | {r['steps']} | "
                     f"{'the held-out family' if r['row'] == 'own' else 'every other family'} | "
                     f"{r['cpu_seconds']:.0f} | {r.get('eval_cpu_seconds', 0):.0f} |")
    lines += ["", f"CPU time of the pass: {cpu['total'] / 60:.1f} CPU-minutes (rendering {cpu['render']:.0f} s, "
              f"training {cpu['train']:.0f} s, evaluation {cpu['eval']:.0f} s, reading {cpu['reading']:.0f} s), "
              f"{o['jobs']} run(s) at a time with {o['threads']} torch thread(s) each on a shared machine "
              "(wall time is no measure).", ""]
    if res.get("png"):
        lines += [f"![abs rel per row with 95 % intervals]({res['png']})", ""]
    return "\n".join(lines)


def plot(path: Path, readings: dict) -> None:
    """PNG: per held-out family and condition, each row's mean abs rel with its 95 % interval."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fams = list(readings)
    fig, axes = plt.subplots(1, len(fams), figsize=(9 * len(fams), 4.2), squeeze=False)
    colours = {"rays": "tab:blue", "blind": "tab:orange", "own": "tab:green", CONSTANT: "tab:gray"}
    for ax, fam in zip(axes[0], fams, strict=True):
        conds = list(readings[fam])
        for k, r in enumerate((*ROWS, CONSTANT)):
            xs, ys, err = [], [], []
            for i, cond in enumerate(conds):
                d = readings[fam][cond]["levels"].get(r)
                if d is not None:
                    xs.append(i + (k - 1.5) * 0.18)
                    ys.append(d.mean)
                    err.append((d.mean - d.lo, d.hi - d.mean))
            if xs:
                ax.errorbar(xs, ys, yerr=np.array(err).T, fmt="o", capsize=3, color=colours[r], label=LABELS[r])
        ax.set_xticks(range(len(conds)), conds, rotation=15)
        ax.set_ylabel("abs rel (distance)")
        ax.set_title(f"held out: {fam}")
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8)
    fig.tight_layout()
    tmp = path.with_name(f".{path.name}.tmp")
    fig.savefig(tmp, dpi=110, format="png")
    plt.close(fig)
    os.replace(tmp, path)


def _jsonable(x):
    if isinstance(x, S.Difference):
        return {k: (list(v) if isinstance(v, tuple) else v) for k, v in x.__dict__.items()}
    if isinstance(x, dict):
        return {k: _jsonable(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [_jsonable(v) for v in x]
    return x


def write_docs(res: dict, docs: Path) -> list[Path]:
    """docs/generic_camera.{md,json,png} (atomically), the readings from ``res``."""
    from urdn_cli.fsutil import write_text_atomic
    from urdn_cli.strictjson import dumps as strict_dumps

    t0 = _self_cpu()
    readings = {fam: read(f) for fam, f in res["families"].items()}
    docs.mkdir(parents=True, exist_ok=True)
    png = docs / "generic_camera.png"
    plot(png, readings)
    res = {**res, "png": png.name}
    res["cpu_seconds"] = {**res["cpu_seconds"], "reading": res["cpu_seconds"].get("reading", 0.0) + _self_cpu() - t0}
    c = res["cpu_seconds"]
    c["total"] = c["render"] + c["train"] + c["eval"] + c["reading"]
    md = write_text_atomic(docs / "generic_camera.md", render(res, readings))
    js = write_text_atomic(docs / "generic_camera.json",
                           strict_dumps({**res, "readings": _jsonable(readings)}, indent=1, default=str) + "\n")
    return [md, js, png]


# ------------------------------------------------------------------ driver
def _commit(root: Path) -> str | None:
    """The git commit of the checkout ``root`` (None outside git), with ``+edits`` when its tracked
    package sources differ from it."""
    try:
        head = subprocess.run(["git", "-C", str(root), "rev-parse", "--short=12", "HEAD"], capture_output=True,
                              text=True, check=True).stdout.strip()
        dirty = subprocess.run(["git", "-C", str(root), "status", "--porcelain", "--untracked-files=no", "--",
                                "urdn_cli"], capture_output=True, text=True, check=True).stdout.strip()
    except (OSError, subprocess.CalledProcessError):
        return None
    return head + ("+edits" if dirty else "")


def command_line(a) -> str:
    return (f"python experiments/generic_camera.py --steps {a.steps} --seeds {','.join(map(str, a.seeds))} "
            f"--holdout {','.join(a.holdout)} --lenses {a.lenses} --size {a.size[0]}x{a.size[1]} "
            f"--sequences {a.sequences} --frames {a.frames} --test-sequences {a.test_sequences} --jobs {a.jobs} "
            f"--threads {a.threads}"
            + ("" if a.conditions == list(CONDITIONS) else f" --conditions '{','.join(a.conditions)}'"))


def _progress(jobs: list[dict], out: Path, stop: threading.Event) -> None:
    """A rich progress bar of every run's steps (read from its metrics.jsonl) until ``stop``."""
    from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn

    with Progress(TextColumn("{task.description}"), BarColumn(), MofNCompleteColumn(), TimeElapsedColumn(),
                  disable=not sys.stderr.isatty()) as bar:
        tasks = {j["name"]: bar.add_task(f"{j['family']} {SHORT[j['row']]} s{j['seed']}", total=j["steps"])
                 for j in jobs}
        while not stop.wait(3.0):
            for j in jobs:
                m = out / "train" / j["name"] / "metrics.jsonl"
                step = 0
                if (out / "train" / j["name"] / DONE).is_file():
                    step = j["steps"]
                elif m.is_file():
                    for ln in m.read_text(errors="replace").splitlines()[-3:][::-1]:
                        try:
                            step = int(json.loads(ln).get("step", 0))
                            break
                        except (ValueError, AttributeError):
                            continue
                bar.update(tasks[j["name"]], completed=step)


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    if argv[:1] == ["--eval-worker"]:
        return eval_worker(Path(argv[1]), Path(argv[2]) if len(argv) > 2 else ROOT)
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--steps", type=int, default=200, help="training steps of every run")
    ap.add_argument("--seeds", default="0,1", help="comma-separated training seeds (at least two)")
    ap.add_argument("--holdout", default="double_sphere", help="comma-separated lens families held out, each in turn")
    ap.add_argument("--lenses", type=int, default=12, help="lenses of the zoo (two per family at 12)")
    ap.add_argument("--size", default="128x96", help="the zoo's and the networks' size WxH")
    ap.add_argument("--data-seed", type=int, default=0)
    ap.add_argument("--sequences", type=int, default=7)
    ap.add_argument("--frames", type=int, default=16)
    ap.add_argument("--test-sequences", type=int, default=3)
    ap.add_argument("--conditions", default=",".join(CONDITIONS), help="the held-out camera's conditions (subset)")
    ap.add_argument("--jobs", type=int, default=2, help="runs at a time (one process each)")
    ap.add_argument("--threads", type=int, default=1, help="torch threads per process")
    ap.add_argument("--out", type=Path, default=ROOT / "runs" / "generic_camera")
    ap.add_argument("--docs", type=Path, default=ROOT / "docs")
    ap.add_argument("--report-only", action="store_true", help="rewrite the docs from OUT/generic_camera.json")
    ap.add_argument("--no-eval", action="store_true", help="train (or reuse) the runs only")
    ap.add_argument("--eval-root", type=Path, default=ROOT,
                    help="the checkout whose `urdn eval` scores the runs (default: this one; the runs keep the "
                         "code stamp of the checkout that trained them)")
    a = ap.parse_args(argv)
    try:
        a.seeds = parse_seeds(a.seeds)
        a.size = parse_size(a.size)
        a.holdout = parse_holdout(a.holdout)
        a.conditions = parse_conditions(a.conditions)
        for name in ("steps", "jobs", "threads", "lenses", "frames"):
            if getattr(a, name) < 1:
                raise Refused(f"--{name} must be at least 1, got {getattr(a, name)}")
        if not 1 <= a.test_sequences < a.sequences - 1:
            raise Refused(f"--test-sequences {a.test_sequences}: need 1 <= test drives < --sequences − 1 "
                          "(a validation and a training drive remain)")
        if a.lenses < 12:
            raise Refused(f"--lenses {a.lenses}: leave-one-family-out needs two lenses of every family (12 or more)")
        if a.report_only and not (a.out / "generic_camera.json").is_file():
            raise Refused(f"{a.out / 'generic_camera.json'}: no results to report (run without --report-only)")
    except Refused as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    if a.report_only:
        res = json.loads((a.out / "generic_camera.json").read_text())
        for p in write_docs(res, a.docs):
            log(f"wrote {p}")
        return 0
    import plan as P

    stamp = P.code_stamp(ROOT)
    a.out.mkdir(parents=True, exist_ok=True)
    spec = zoo_spec(a)
    zoo, render_cpu = ensure_zoo(a.out, spec)
    all_lenses = zoo_lenses(zoo)
    held = {f: sorted(ln["name"] for ln in all_lenses if ln["family"] == f) for f in a.holdout}
    test_lenses = [ln for ln in all_lenses if ln["family"] in a.holdout]
    sets, pcpu = ensure_perturbed(a.out, zoo, spec, test_lenses, a.conditions)
    render_cpu += pcpu
    jobs = [{**j, "code_stamp": stamp} for j in plan_runs(a.holdout, a.seeds, a.steps, spec, stamp)]
    finished_now = sum((a.out / "train" / j["name"] / DONE).is_file() for j in jobs)
    log(f"plan: {len(jobs)} runs of {a.steps} steps ({finished_now} finished), "
        f"{len(a.conditions)} conditions of the held-out lenses per run, code stamp {stamp}")

    def one(job: dict) -> dict:
        fam_sets = {c: {ln: p for ln, p in per.items() if ln in held[job["family"]]} for c, per in sets.items()}
        rec = train_job(job, a.out, zoo, a.threads)
        log(f"trained {job['family']} {SHORT[job['row']]} seed {job['seed']} ({rec['cpu_seconds']:.0f} CPU s); "
            "evaluating")
        if a.no_eval:
            return {**rec, "eval_cpu_seconds": 0.0}
        ev = eval_job(job, a.out, fam_sets, a.threads, a.eval_root.resolve())
        return {**rec, "eval_cpu_seconds": ev["cpu_seconds"]}

    stop = threading.Event()
    bar = threading.Thread(target=_progress, args=(jobs, a.out, stop), daemon=True)
    bar.start()
    records, failed = [], []
    with ThreadPoolExecutor(a.jobs) as pool:
        futures = [(j, pool.submit(one, j)) for j in jobs]
        for j, fut in futures:
            try:
                records.append(fut.result())
            except Exception as e:  # noqa: BLE001 - one failed run is reported, the others go on
                failed.append(f"{j['name']}: {e}")
                log(f"FAILED {e}")
    stop.set()
    bar.join()
    if a.no_eval:
        log(f"trained {len(records)} run(s), {len(failed)} failed; nothing evaluated (--no-eval)")
        return 1 if failed else 0
    families = collect(a.out, jobs, held)
    eval_stamp = P.code_stamp(a.eval_root) if a.eval_root.resolve() != ROOT else stamp
    eval_commit = _commit(a.eval_root)
    res = {"format": FORMAT, "command": command_line(a), "code_stamp": stamp, "commit": _commit(ROOT),
           "eval_code_stamp": eval_stamp, "eval_commit": eval_commit,
           "options": {"steps": a.steps, "seeds": a.seeds, "holdout": a.holdout, "lenses": a.lenses,
                       "size": list(a.size), "data_seed": a.data_seed, "sequences": a.sequences, "frames": a.frames,
                       "test_sequences": a.test_sequences, "jobs": a.jobs, "threads": a.threads,
                       "conditions": a.conditions},
           "conditions": {k: list(v) if v else None for k, v in CONDITIONS.items()},
           "zoo": [{k: ln[k] for k in ("name", "family", "hfov_deg", "model", "params")} for ln in all_lenses],
           "runs": [{k: r[k] for k in ("family", "row", "seed", "steps", "key", "cpu_seconds", "wall_seconds",
                                       "eval_cpu_seconds", "output", "code_stamp", "settings")} for r in records],
           "families": families, "failed": failed,
           "cpu_seconds": {"render": render_cpu, "train": sum(r["cpu_seconds"] for r in records),
                           "eval": sum(r["eval_cpu_seconds"] for r in records), "reading": 0.0}}
    from urdn_cli.fsutil import write_text_atomic
    from urdn_cli.strictjson import dumps as strict_dumps

    write_text_atomic(a.out / "generic_camera.json", strict_dumps(res, indent=1, default=str) + "\n")
    if failed:
        log(f"{len(failed)} run(s) failed; the docs are not written (OUT/generic_camera.json holds the rest)")
        return 1
    for p in write_docs(res, a.docs):
        log(f"wrote {p}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
