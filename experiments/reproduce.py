"""Reproduce the paper's claims in miniature on synthetic data and regenerate ``docs/results.md``.

    python experiments/reproduce.py [--steps 500] [--seeds 0,1] [--out runs/reproduce] [--jobs 2]

1. Table 1, like for like: raw distorted frames (brown_conrady) against their rectified pinhole
   counterpart, both trained at 224×64 (the same number of pixels), both scored on camera-frame z with
   pixel-centre rounding (``urdn_cli.evaluate.compare``), in each camera's own full view and on the
   LiDAR points both see; each view's floor (the perfect predictor's abs rel) beside it.
2. Table 2 as the paper has it, cumulative: full; −BS; −BS −SR; −BS −SR −CSDCL
   (``--leave-one-out`` adds the leave-one-out rows as a second table).
3. The 190° fisheye, with the paper's full-resolution loss and with each scale's loss at its own size,
   reported against LiDAR and, on validation, against the best constant distance.
4. Six KITTI-like calibrations trained together against one calibration, at the same steps, each
   scored on its own test frames.
5. Deployment: the raw and the rectified models on frames rendered with the focal length off by
   ±2 % and ±5 %; and the share of the field of view that rectification crops away.

Every row trains once per seed; the reading compares each difference with the seed spread
(``experiments/reading.py``). Runs train in ``--jobs`` processes (one per run, ``--threads`` torch
threads each) in the order of ``experiments/plan.py`` (both seeds of raw and rectified first). A finished
run is reused when its key (the full resolved config and the dataset) and its code stamp (the sources
that affect training) both match; an interrupted run resumes from its ``last.pt``. docs/results.md and
docs/results.json are written only when every run of the plan has finished; otherwise the report of the
runs so far goes to ``OUT/results_partial.md`` (and ``.json``).
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import shutil
import sys
import time
from dataclasses import asdict
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
import plan as P  # noqa: E402

ROOT = P.ROOT
sys.path.insert(0, str(ROOT))

import reading as R  # noqa: E402
import stats as S  # noqa: E402

from urdn_cli.evaluate.metrics import METRICS, compute_errors, mean_errors  # noqa: E402
from urdn_cli.fsutil import write_text_atomic  # noqa: E402
from urdn_cli.train.run_folder import RunFolder  # noqa: E402
from urdn_cli.train.terms import TERMS  # noqa: E402

PERTURB = (-0.05, -0.02, 0.0, 0.02, 0.05)
DEPLOY_SEQUENCES = 3
"""Drives of each deployment scene: every frame of the three is scored, each drive a block of the statistics."""
DONE = "done.json"
READY = ".reproduce_ready.json"


def log(msg: str) -> None:
    print(f"[{time.strftime('%H:%M:%S')}] {msg}", flush=True)


def cpu_seconds(children: bool = True) -> float:
    """User + system CPU of this process and (``children``) its waited-for children (DataLoader workers;
    in the main process, the pool's run processes once the pool has closed)."""
    s = resource.getrusage(resource.RUSAGE_SELF)
    total = s.ru_utime + s.ru_stime
    if children:
        c = resource.getrusage(resource.RUSAGE_CHILDREN)
        total += c.ru_utime + c.ru_stime
    return total


# ------------------------------------------------------------------ datasets
def ensure_dataset(spec: P.DataSpec, out: Path, threads: int = 1) -> Path:
    """Render ``spec`` once (one process at a time; the others wait for it) and return its folder."""
    from urdn_cli.data.synthetic.writer import SynthOptions, synthesize
    from urdn_cli.locking import exclusive

    folder = spec.folder(out)
    want = asdict(spec)
    with exclusive(folder.parent / f"{spec.name}.prep", "dataset preparation", wait=6 * 3600):
        ready = folder / READY
        if ready.is_file() and json.loads(ready.read_text()) == json.loads(json.dumps(want)):
            return folder
        log(f"rendering dataset {spec.name}")
        synthesize(SynthOptions(out=folder, overwrite=True, threads=threads, **spec.synth_options()))
        if spec.dates > 1:
            write_one_calibration_split(folder)
            write_six_equal_split(folder)
        write_text_atomic(ready, json.dumps(want))
    return folder


def one_calibration_lines(lines: list[str]) -> list[str]:
    """The split lines of the first date's camera 02 (``l``) of a multi-date KITTI split."""
    parsed = [ln.split() for ln in lines if ln.strip()]
    if not parsed:
        return []
    first = sorted(p[0].split("/")[0] for p in parsed)[0]
    return [" ".join(p) for p in parsed if p[0].split("/")[0] == first and p[2] == "l"]


def six_equal_lines(lines: list[str], n: int) -> list[str]:
    """``n`` training lines spread evenly over the calibrations (date, side) of a multi-date KITTI split:
    round-robin over the calibrations in sorted order, each calibration's lines taken evenly spaced."""
    parsed = [ln.split() for ln in lines if ln.strip()]
    groups: dict[tuple[str, str], list[list[str]]] = {}
    for p in parsed:
        groups.setdefault((p[0].split("/")[0], p[2]), []).append(p)
    keys = sorted(groups)
    if not keys:
        return []
    base, extra = divmod(n, len(keys))
    out = []
    for i, k in enumerate(keys):
        g = groups[k]
        m = min(len(g), base + (1 if i < extra else 0))
        idx = np.linspace(0, len(g) - 1, m).round().astype(int) if m else []
        out += [" ".join(g[j]) for j in idx]
    return out


def write_six_equal_split(root: Path) -> None:
    """``splits/six_equal/``: as many training lines as ``one_calibration``'s, spread over every calibration
    (``plan.SIX_EQUAL_SPLIT``); validation and test are ``eigen``'s."""
    n = len([ln for ln in (root / "splits" / P.ONE_CALIBRATION_SPLIT / "train_files.txt").read_text().splitlines()
             if ln.strip()])
    for part in ("train", "val", "test"):
        src = (root / "splits" / "eigen" / f"{part}_files.txt").read_text().splitlines()
        keep = six_equal_lines(src, n) if part == "train" else [ln for ln in src if ln.strip()]
        write_text_atomic(root / "splits" / P.SIX_EQUAL_SPLIT / f"{part}_files.txt", "\n".join(keep) + "\n")


def write_one_calibration_split(root: Path) -> None:
    """``splits/one_calibration/{train,val,test}_files.txt`` from the ``eigen`` split
    (``plan.ONE_CALIBRATION_SPLIT``)."""
    for part in ("train", "val", "test"):
        src = root / "splits" / "eigen" / f"{part}_files.txt"
        keep = one_calibration_lines(src.read_text().splitlines())
        write_text_atomic(root / "splits" / P.ONE_CALIBRATION_SPLIT / f"{part}_files.txt", "\n".join(keep) + "\n")


# ------------------------------------------------------------------ training
def resolved_config(run: P.RunSpec, data_root: Path, out: Path):
    from urdn_cli.train.config import build

    return build("tiny", {}, None, [*run.settings(), f"data.luts={out / 'luts'}"], {"data": {"root": str(data_root)}})


def _keys(s: dict) -> set:
    """The run keys a summary answers to: its own, and those it was verified under (``verified_keys``)."""
    return {s.get("key"), *s.get("verified_keys", [])}


def finished(folder: Path, key: str, stamps: set[str] | str) -> dict | None:
    """The run's summary when it finished with this key under one of ``stamps`` (code stamps), or was
    verified under them (``verified_keys``, ``verified_stamps``: see ``_verify_job``)."""
    f = folder / DONE
    if not f.is_file():
        return None
    s = json.loads(f.read_text())
    stamps = {stamps} if isinstance(stamps, str) else set(stamps)
    ok = s.get("code_stamp") in stamps or bool(stamps & set(s.get("verified_stamps", [])))
    return s if key in _keys(s) and ok else None


def stale(folder: Path, key: str, stamp: str, adopted: bool = False) -> bool:
    """The run finished with this key (or, ``adopted``, with a compatible config: ``adoptable``) under
    other code or another key that nobody has verified against ``stamp``."""
    f = folder / DONE
    if not f.is_file():
        return False
    s = json.loads(f.read_text())
    return (key in _keys(s) or adopted) and finished(folder, key, stamp) is None


def compatible(old: dict, new: dict) -> bool:
    """Whether a run's stored config (its ``config.toml``) agrees with ``new`` (``TrainConfig.to_dict()``)
    on every setting both have (folder paths and the ``[resolved]`` table aside): a field added to or
    dropped from the config since is no difference of settings (whether it changed behaviour is what
    ``retrains_same`` checks)."""
    norm = json.loads(json.dumps(new, default=str))
    for section, vals in old.items():
        if section == "resolved" or not isinstance(vals, dict) or not isinstance(norm.get(section), dict):
            continue
        for k, v in vals.items():
            if section == "data" and k in ("root", "luts"):
                continue
            if k in norm[section] and json.loads(json.dumps(v, default=str)) != norm[section][k]:
                return False
    return True


def adoptable(out: Path, run: P.RunSpec, key: str, config: dict) -> Path | None:
    """Another folder of the same row and seed whose stored config is ``compatible`` with ``config`` (its key
    differs only because the config gained or lost a field): a finished one first, else the most recent."""
    import tomllib

    here = P.run_folder(out, run, key)
    found = []
    for d in sorted(here.parent.glob(here.name.rsplit("-", 1)[0] + "-*")):
        if d == here or ".stale-" in d.name or not RunFolder(d).config.is_file():
            continue
        try:
            old = tomllib.loads(RunFolder(d).config.read_text())
        except (OSError, tomllib.TOMLDecodeError):
            continue
        if compatible(old, config):
            found.append(((d / DONE).is_file(), d.stat().st_mtime, d))
    return max(found)[2] if found else None


LOSS_FIELDS = (*TERMS, "lr")
VERIFY_STEPS = 2


def step_losses(metrics: Path, n: int) -> list[dict]:
    """The loss terms of the first ``n`` step records of a metrics.jsonl."""
    out = []
    for line in metrics.read_text().splitlines():
        r = json.loads(line)
        if "val" in r or "loss" not in r:
            continue
        out.append({k: r.get(k) for k in ("step", *LOSS_FIELDS)})
        if len(out) == n:
            break
    return out


def retrains_same(cfg, out: Path, folder: Path) -> bool:
    """Whether training ``cfg`` for ``VERIFY_STEPS`` steps with the code as it is now (a scratch folder,
    the same config, seed and schedule) logs the same loss terms, bit for bit, as the run in ``folder``."""
    from urdn_cli.train.trainer import Trainer
    from urdn_cli.train.training_data import open_training_data

    metrics = RunFolder(folder).metrics
    old = step_losses(metrics, VERIFY_STEPS) if metrics.is_file() else []
    if len(old) < VERIFY_STEPS:
        return False
    scratch = out / "verify" / folder.name
    shutil.rmtree(scratch, ignore_errors=True)
    try:
        Trainer(cfg, scratch, open_training_data(cfg)).run(stop_after=VERIFY_STEPS)
        new = step_losses(RunFolder(scratch).metrics, VERIFY_STEPS)
    finally:
        shutil.rmtree(scratch, ignore_errors=True)
    return same_steps(old, new)


def _verify_job(job: dict) -> str | None:
    """``retrains_same`` for a finished run of other code: when it matches, add this code stamp to the
    run's ``verified_stamps`` (the run is then reused: a refactor that keeps training bit-identical does
    not cost the pass its runs). Returns the stamp when it matched."""
    import torch

    torch.set_num_threads(job["threads"])
    stamp = P.code_stamp()
    out, folder = Path(job["out"]), Path(job["folder"])
    run = P.RunSpec(**{k: (tuple(v) if k == "sets" else v) for k, v in job["run"].items()})
    spec = P.DataSpec(**{k: (tuple(v) if k == "size" else v) for k, v in job["data"].items()})
    cfg = resolved_config(run, ensure_dataset(spec, out, job["threads"]), out)
    same = retrains_same(cfg, out, folder)
    if same:
        s = json.loads((folder / DONE).read_text())
        s["verified_stamps"] = sorted(set(s.get("verified_stamps", [])) | {stamp})
        if job["key"] != s.get("key"):
            s["verified_keys"] = sorted(set(s.get("verified_keys", [])) | {job["key"]})
        write_text_atomic(folder / DONE, json.dumps(s, default=str))
    log(f"  {run.row} seed {run.seed}: its first {VERIFY_STEPS} steps with code {stamp} "
        + ("match bit for bit: reused" if same else "differ: it trains again"))
    return stamp if same else None


def same_steps(old: list[dict], new: list[dict]) -> bool:
    """Whether two runs' first ``VERIFY_STEPS`` step records (``step_losses``) are identical."""
    return len(new) == VERIFY_STEPS and new == old


def _train_job(job: dict) -> dict:
    """Train one run in this (fresh) process; returns its summary (also written to ``folder/done.json``)."""
    import torch

    torch.set_num_threads(job["threads"])
    stamp = P.code_stamp()  # the sources this process is about to import
    out, folder = Path(job["out"]), Path(job["folder"])
    run = P.RunSpec(**{k: (tuple(v) if k == "sets" else v) for k, v in job["run"].items()})
    spec = P.DataSpec(**{k: (tuple(v) if k == "size" else v) for k, v in job["data"].items()})
    c0, t0 = cpu_seconds(), time.perf_counter()
    data = ensure_dataset(spec, out, job["threads"])
    from urdn_cli.train.trainer import Trainer
    from urdn_cli.train.training_data import open_training_data

    cfg = resolved_config(run, data, out)
    stamp_file = folder / "code_stamp.json"
    resume = RunFolder(folder).last.exists()
    seen = json.loads(stamp_file.read_text()) if stamp_file.is_file() else {}
    stamps = [*seen.get("earlier", []), seen["code_stamp"]] if "code_stamp" in seen else []
    if folder.exists() and (seen.get("code_stamp") != stamp or seen.get("key") != job["key"]):
        if resume and retrains_same(cfg, out, folder):
            log(f"  {run.row} seed {run.seed}: partial run of code {seen.get('code_stamp')}; its first "
                f"{VERIFY_STEPS} steps retrain bit for bit with {stamp}: resuming it")
        else:  # a partial run of other code: start again, keeping the old folder aside
            shutil.move(str(folder), str(folder) + f".stale-{int(time.time())}")
            resume, stamps = False, []
    folder.mkdir(parents=True, exist_ok=True)
    write_text_atomic(stamp_file, json.dumps({"code_stamp": stamp, "key": job["key"],
                                              "earlier": [x for x in stamps if x != stamp]}))
    log(f"  training {run.row} seed {run.seed}{' (resumed)' if resume else ''} → {folder.name}")
    # CPU so far, written as it trains: a resumed run counts the CPU of its interrupted part too
    # (steps after its last checkpoint included: they were spent)
    progress = folder / "cpu.json"
    prior = json.loads(progress.read_text()).get("cpu_seconds", 0.0) if resume and progress.is_file() else 0.0
    c1, t1 = cpu_seconds(), time.perf_counter()
    c_data = c1 - c0  # rendering the dataset (when this run did), checking a partial run

    def on_log(rec: dict) -> None:
        if int(rec.get("step", 0)) % 10 == 0:
            write_text_atomic(progress, json.dumps({"cpu_seconds": prior + cpu_seconds() - c1,
                                                    "step": rec.get("step")}))

    summary = Trainer(cfg, folder, open_training_data(cfg), resume=resume, on_log=on_log).run()
    summary.update(row=run.row, seed=run.seed, key=job["key"], code_stamp=stamp, resumed=resume,
                   earlier_stamps=[x for x in stamps if x != stamp],
                   cpu_seconds=prior + cpu_seconds() - c1, wall_seconds=time.perf_counter() - t1,
                   data_cpu_seconds=c_data, data_wall_seconds=t1 - t0)
    write_text_atomic(folder / DONE, json.dumps(summary, default=str))
    log(f"  {run.row} seed {run.seed}: {summary['steps']} steps, {summary['cpu_seconds']:.0f} s CPU, "
        f"{summary['wall_seconds']:.0f} s wall")
    if summary["steps"] != run.steps:
        log(f"  warning: {run.row} seed {run.seed} trained {summary['steps']} of the pass's {run.steps} steps "
            "(its epochs ended first: see plan.STEPS_GOVERN)")
    return summary


def foreign_stamps(out: Path, jobs: list[dict], stamp: str) -> str | None:
    """With ``--no-train``: why ``out`` cannot be reported as it is — its finished runs were all trained by
    other code (and none verified against ``stamp``) — or None (nothing there yet, or some runs of this code)."""
    done = [Path(j["folder"]) / DONE for j in jobs]
    summaries = [json.loads(f.read_text()) for f in done if f.is_file()]
    if not summaries or any(s.get("code_stamp") == stamp or stamp in s.get("verified_stamps", []) for s in summaries):
        return None
    theirs = sorted({str(s.get("code_stamp")) for s in summaries})
    return (f"its {len(summaries)} finished run(s) were trained by code {', '.join(theirs)}, this checkout is {stamp}: "
            "run without --no-train to check them (their first steps bit for bit) or retrain them")


def unfinished_cpu(jobs: list[dict], done: set[str]) -> float:
    """CPU seconds spent so far on the runs not finished (their ``cpu.json``, written as they train)."""
    total = 0.0
    for j in jobs:
        f = Path(j["folder"]) / "cpu.json"
        if j["folder"] not in done and f.is_file():
            total += float(json.loads(f.read_text()).get("cpu_seconds", 0.0))
    return total


def jobs_for(runs: list[P.RunSpec], specs: dict[str, P.DataSpec], out: Path, threads: int,
             quiet: bool = False) -> list[dict]:
    """Each run with its key and folder (keys come from the resolved config, built here without data)."""
    jobs = []
    for r in runs:
        spec = specs[r.data]
        cfg = resolved_config(r, spec.folder(out), out)
        key = P.run_key(cfg.to_dict(), spec)
        folder = P.run_folder(out, r, key)
        adopted = None if folder.exists() else adoptable(out, r, key, cfg.to_dict())
        if adopted is not None and not quiet:
            log(f"  {r.row} seed {r.seed}: no folder for key {key}; {adopted.name} has a compatible config "
                "(it is checked before it is reused or resumed)")
        jobs.append({"run": asdict(r), "data": asdict(spec), "out": str(out), "key": key,
                     "folder": str(adopted or folder), "adopted": adopted is not None, "threads": threads})
    return jobs


def in_pool(fn, jobs: list[dict], jobs_at_once: int) -> list:
    """``fn`` over the jobs in order, ``jobs_at_once`` fresh processes at a time (one process per job, so
    each imports the code as it is when the job starts and its CPU time is its own)."""
    if not jobs:
        return []
    import multiprocessing as mp

    with mp.get_context("spawn").Pool(jobs_at_once, maxtasksperchild=1) as pool:
        return list(pool.imap_unordered(fn, jobs, chunksize=1))


class _guarded:
    """A pool job that logs its failure (``folder/error.txt``) and returns None: one bad run must not end
    a pass of hours."""

    def __init__(self, fn) -> None:
        self.fn = fn

    def __call__(self, job: dict):
        import traceback

        try:
            return self.fn(job)
        except Exception:  # noqa: BLE001 - logged with its traceback
            text = traceback.format_exc()
            folder = Path(job["folder"])
            folder.mkdir(parents=True, exist_ok=True)
            write_text_atomic(folder / "error.txt", text)
            log(f"  {job['run']['row']} seed {job['run']['seed']} FAILED: {text.strip().splitlines()[-1]}")
            return None


# ------------------------------------------------------------------ evaluation
N_BOOT = 4000
"""Bootstrap draws of every interval (``stats.paired_difference``, rng 0: the report is deterministic)."""


def relative(path: str | Path) -> str:
    """``path`` relative to the repository (results.json holds no machine's absolute paths)."""
    p = Path(path).resolve()
    try:
        return p.relative_to(ROOT).as_posix()
    except ValueError:
        return Path(os.path.relpath(p, ROOT)).as_posix()


def _world_of(job: dict) -> str:
    return job["run"]["data"]


def world_info(root: Path) -> tuple[dict, object]:
    """A KITTI-like world's test set under the comparison protocol: each frame's sequence, the floors (the
    perfect predictor; also under Monodepth2's defaults), the best constant frame by frame, the LiDAR
    points each camera's own view scores, each camera's native size and the training frames."""
    from urdn_cli import data as D
    from urdn_cli.calib import read_camera
    from urdn_cli.evaluate import compare as C

    cs = C.build(root)
    md2 = C.build(root, rounding="kitti", rect_value="lidar_x")
    floors = C.floors(cs)
    calib = next(root.glob("*/calib_cam_to_cam.txt"))
    raw, rect = read_camera(calib, camera="02"), read_camera(calib, camera="02", rectified=True)
    try:
        train = len(D.read_split(D.split_path(root, "eigen", "train")))
    except Exception:  # noqa: BLE001 - a count for the report only
        train = None
    return {"n_test_frames": len(cs.lines), "sequences": cs.sequences, "floors": floors,
            "floors_monodepth2_defaults": {c: C.score(md2.maps["own"][c], C.perfect(md2.frames[c]), "own")
                                           for c in C.CAMERAS},
            "constants": C.constants(cs),
            "points": {c: floors["own"][c]["n_pixels"] for c in C.CAMERAS},
            "sizes": {"raw": [raw.width, raw.height], "rectified": [rect.width, rect.height]},
            "train_frames": train}, cs


def _per_frame(per_image: list[dict], *keys: str) -> dict:
    """The per-frame columns ``keys`` of ``evaluate``'s per-image rows (split order)."""
    return {k: [r.get(k) for r in per_image] for k in keys}


def evaluate_pass(out: Path, specs: dict[str, P.DataSpec], jobs: list[dict], stamps: set[str]) -> dict:
    """Every finished run's numbers (runs finished under one of ``stamps``), each with its per-frame
    metrics (the paired statistics of ``render`` need them): ``results.json``'s content. Paths are
    relative to the repository."""
    from urdn_cli.evaluate import compare as C
    from urdn_cli.evaluate.pipeline import evaluate

    done = {}
    for j in jobs:
        s = finished(Path(j["folder"]), j["key"], stamps)
        if s is not None:
            done[(j["run"]["row"], j["run"]["seed"])] = (j, s)
    res: dict = {"runs": [], "worlds": {}, "table1": {}, "table2": {}, "leave_one_out": {}, "fisheye": {},
                 "many": {}, "curves": {}}
    for (row, seed), (j, s) in done.items():
        res["runs"].append({"row": row, "seed": seed, "world": _world_of(j), "key": j["key"],
                            "folder": relative(j["folder"]),
                            **{k: s.get(k) for k in ("steps", "cpu_seconds", "wall_seconds", "skipped_steps",
                                                     "resumed", "code_stamp", "data_cpu_seconds")}})
    sets = {}
    for (row, seed), (j, s) in sorted(done.items(), key=lambda x: (x[0][1], x[0][0])):
        table = j["run"]["table"]
        if table not in TABLE1_TABLES:
            continue
        world = _world_of(j)
        root = specs[world].folder(out)
        if world not in sets:
            if not (root / READY).is_file():
                continue
            log(f"evaluating: the comparison protocol's ground truth, floors and constants of {world}")
            res["worlds"][world], sets[world] = world_info(root)
        camera = "rectified" if base_row(row) == "rectified" else "raw"
        m = C.evaluate_model(sets[world], checkpoint(j, s), camera)
        key = "table1" if base_row(row) in ("raw", "rectified") else table
        res[key].setdefault(row, {})[str(seed)] = {"world": world, **m, "validation": _validation(s)}
        log(f"  {row} seed {seed}: own {m['own']['abs_rel']:.3f}, shared {m['shared']['abs_rel']:.3f}")
    main_world = "kitti" if "kitti" in res["worlds"] else next(iter(res["worlds"]), None)
    if main_world is not None:  # the first world's floors head Table 1 (and its plot)
        res["floors"] = res["worlds"][main_world]["floors"]
        res["floors_monodepth2_defaults"] = res["worlds"][main_world]["floors_monodepth2_defaults"]
        res["n_test_frames"] = res["worlds"][main_world]["n_test_frames"]
    for (row, seed), (j, s) in done.items():
        table, world = j["run"]["table"], _world_of(j)
        if table == "fisheye":
            ev = evaluate(specs[world].folder(out), split="eigen", checkpoint=checkpoint(j, s), gt="velodyne",
                          camera="raw", details=True)
            res["fisheye"].setdefault(row, {})[str(seed)] = {
                "world": world, "lidar": ev.report["metrics"], "best_constant": ev.report.get("best_constant"),
                "per_frame": _per_frame(ev.per_image, "abs_rel", "constant_abs_rel", "sequence"),
                "validation": _validation(s)}
        elif table == "many":
            # both on the whole test split (Garg crop as for "eigen"); each row reads its own calibrations
            ev = evaluate(specs[world].folder(out), split="eigen", checkpoint=checkpoint(j, s),
                          gt="velodyne", details=True)
            rep = ev.report
            res["many"].setdefault(row, {})[str(seed)] = {
                "world": world, "all": rep["metrics"], "best_constant": rep.get("best_constant"),
                "by_calibration": rep["by_calibration"], "validation": _validation(s),
                "per_frame": _per_frame(ev.per_image, "abs_rel", "calibration", "sequence",
                                        "calibration_constant_abs_rel")}
        elif table == "curve":
            res["curves"].setdefault(row, {})[str(seed)] = validation_curve(RunFolder(j["folder"]).metrics)
    seeds = sorted({k[1] for k in done if k[0] == "raw" and ("rectified", k[1]) in done})
    if seeds and "kitti" in specs:
        log("deployment: perturbed focal length")
        res["deployment"] = deployment(specs["kitti"].folder(out), out,
                                       [(checkpoint(*done[("raw", s)]), checkpoint(*done[("rectified", s)]))
                                        for s in seeds], specs["kitti"].seed, specs["kitti"].frames)
        res["deployment_seeds"] = seeds
    kitti = specs["kitti"].folder(out) if "kitti" in specs else None
    res["fov_cropped"] = fov_rows(kitti) if kitti is not None and (kitti / READY).is_file() else []
    return res


TABLE1_TABLES = ("table1", "table2", "leave_one_out")
"""The tables scored under the comparison protocol (raw and rectified views of a KITTI-like world)."""


def base_row(row: str) -> str:
    """A row's id without its world suffix (``"raw w1"`` -> ``"raw"``): the rows of one comparison in
    every world (``stats.Pair.group`` tells the worlds apart)."""
    import re

    return re.sub(r" w\d+$", "", row)


def validation_curve(metrics: Path) -> list[dict]:
    """Every validation record of a run's metrics.jsonl: step, abs rel, the best constant's abs rel."""
    out = []
    if not metrics.is_file():
        return out
    for line in metrics.read_text().splitlines():
        r = json.loads(line)
        val = r.get("val")
        if isinstance(val, dict) and (val.get("metrics") or {}).get("abs_rel") is not None:
            out.append({"step": int(r.get("step", 0)), "abs_rel": float(val["metrics"]["abs_rel"]),
                        "best_constant_abs_rel": (val.get("best_constant") or {}).get("abs_rel")})
    return out


def checkpoint(job: dict, summary: dict) -> Path:
    """A finished run's last checkpoint, inside its folder (the folder may have moved since it trained)."""
    return RunFolder(job["folder"]).checkpoints / Path(summary["checkpoint"]).name


def _validation(summary: dict) -> dict | None:
    """(validation abs_rel, best-constant abs_rel) of a run's last validation, or None."""
    val = summary.get("validation") or {}
    a = (val.get("metrics") or {}).get("abs_rel")
    c = (val.get("best_constant") or {}).get("abs_rel")
    return None if a is None or c is None else {"abs_rel": float(a), "best_constant_abs_rel": float(c)}


# ------------------------------------------------------------------ field of view
def fov_rows(kitti: Path) -> list[tuple[str, float]]:
    """Share of each raw camera's field of view that rectification crops away."""
    from urdn_cli.calib import read_camera
    from urdn_cli.cameras import create
    from urdn_cli.data.synthetic import presets as SP
    from urdn_cli.rectify import fov_share_kept, rotation_between

    raw, rect = SP.kitti_raw_camera(), SP.kitti_rect_camera()
    rows = [("KITTI camera 02, raw 1392x512 → KITTI's rectified 1242x375",
             1 - fov_share_kept(raw, rect, rotation_between(raw, rect)))]
    calib = next(kitti.glob("*/calib_cam_to_cam.txt"))
    sraw, srect = read_camera(calib, camera="02"), read_camera(calib, camera="02", rectified=True)
    rows.append((f"synthetic KITTI raw {sraw.width}x{sraw.height} → rectified {srect.width}x{srect.height}",
                 1 - fov_share_kept(sraw, srect, rotation_between(sraw, srect))))
    fe = SP.woodscape_camera()
    k1 = fe.params["k1"]
    pin = create("rectilinear", fe.width, fe.height, fx=k1, fy=k1 * fe.params["aspect_ratio"],
                 cx=fe.params["cx"], cy=fe.params["cy"])
    rows.append(("WoodScape FV 1280x966 → pinhole of the same size and centre focal length",
                 1 - fov_share_kept(fe, pin)))
    return rows


# ------------------------------------------------------------------ deployment
def scene_lines(folder: Path) -> list:
    """Every distinct split line of a rendered scene (all its split files: every drive, not only the test
    one), in (drive, frame, side) order."""
    from urdn_cli import data as D

    seen = {}
    for f in sorted((folder / "splits").glob("*/*_files.txt")):
        for ln in D.read_split(f):
            seen.setdefault((ln.folder, ln.frame, ln.side), ln)
    return [seen[k] for k in sorted(seen)]


def deployment(nominal: Path, out: Path, pairs: list[tuple[Path, Path]], seed: int, frames: int) -> list[dict]:
    """Evaluate (raw, rectified) model pairs, one per training seed, on frames rendered with a perturbed
    focal length (dense ground truth, camera z): every frame of ``DEPLOY_SEQUENCES`` drives of one unseen
    scene (the same scene at every focal). Each row holds the mean over the pairs, every pair's abs_rel,
    every pair's per-frame abs_rel (``raw_frames``, ``rectified_frames``: one list per pair) and each
    frame's drive (``sequences``)."""
    import cv2
    import torch

    from urdn_cli import data as D
    from urdn_cli.calib import read_camera
    from urdn_cli.data.synthetic import presets as SP
    from urdn_cli.data.synthetic.writer import SynthOptions, synthesize
    from urdn_cli.evaluate.pipeline import images_to_batch, read_image
    from urdn_cli.nets import load_predictor
    from urdn_cli.rectify import remap_grid, rotation_between

    calib = next(nominal.glob("*/calib_cam_to_cam.txt"))
    nom_raw = read_camera(calib, camera="02")
    nom_rect = read_camera(calib, camera="02", rectified=True)
    Rm = rotation_between(nom_raw, nom_rect)
    grid, gvalid = remap_grid(nom_raw, nom_rect, Rm)
    models = [(load_predictor(a), load_predictor(b)) for a, b in pairs]
    rows = []
    for d in PERTURB:
        folder = out / "data" / f"deploy_{d:+.2f}"
        want = {"focal": d, "sequences": DEPLOY_SEQUENCES}
        if not ((folder / READY).is_file() and json.loads((folder / READY).read_text()) == want):
            base = SP.kitti_raw_camera()
            cam = base.with_params(fx=base.params["fx"] * (1 + d), fy=base.params["fy"] * (1 + d))
            f = out / "data" / f"deploy_{d:+.2f}.yaml"
            f.parent.mkdir(parents=True, exist_ok=True)
            f.write_text(cam.to_yaml())
            synthesize(SynthOptions(out=folder, camera=str(f), size=P.KITTI_RENDER, sequences=DEPLOY_SEQUENCES,
                                    frames=frames, seed=seed + 1000, lidar_azimuth_step=0.72, overwrite=True))
            write_text_atomic(folder / READY, json.dumps(want))
        true_raw = read_camera(next(folder.glob("*/calib_cam_to_cam.txt")), camera="02")
        true_rays, _ = true_raw.unproject(true_raw.pixel_grid())
        lines = scene_lines(folder)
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
            z = X @ Rm[2]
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
                     "raw": {k: float(v) for k, v in mean_errors(ra).items()},
                     "rectified": {k: float(v) for k, v in mean_errors(rb).items()},
                     "raw_seeds": [float(r["abs_rel"]) for r in ra],
                     "rectified_seeds": [float(r["abs_rel"]) for r in rb],
                     "raw_frames": [[float(e["abs_rel"]) for e in x] for x in per_a],
                     "rectified_frames": [[float(e["abs_rel"]) for e in x] for x in per_b],
                     "sequences": [ln.folder for ln in lines]})
        log(f"  focal {d:+.0%}: raw abs_rel {rows[-1]['raw']['abs_rel']:.3f}, "
            f"rectified-by-nominal abs_rel {rows[-1]['rectified']['abs_rel']:.3f}")
    return rows


# ------------------------------------------------------------------ report
def seed_values(per_seed: dict, *path: str) -> list[float]:
    """One metric of every seed of a row (seed order): ``per_seed[seed][path...]``."""
    out = []
    for _s, v in sorted(per_seed.items(), key=lambda kv: int(kv[0])):
        for p in path:
            v = v[p]
        out.append(float(v))
    return out


def _seeds(per_seed: dict) -> str:
    return ", ".join(sorted(per_seed, key=int))


def _vals(v: list[float]) -> str:
    return " / ".join(f"{x:.3f}" for x in v)


TABLE1_PAPER = R.PAPER_TABLE1
TABLE2_PAPER = R.PAPER_TABLE2
MARGIN = 0.01
"""The non-inferiority margin (abs rel) of every "not worse" claim, fixed before the pass: raw against
rectified (Table 1), the fisheye's native-size loss against the full-resolution one, several calibrations
against one."""


def _interval(d: S.Difference) -> str:
    f = R._f
    return f"{f(d.mean)} [{f(d.lo)}, {f(d.hi)}]"


def rows_of(res: dict, table: str, base: str) -> dict[str, dict]:
    """``{row: per_seed}`` of a table's rows whose id without its world suffix is ``base`` (``base_row``)."""
    return {row: per for row, per in res.get(table, {}).items() if base_row(row) == base}


def comparison_runs(res: dict, table: str, base: str, view: str, metric: str = "abs_rel") -> list[S.Run]:
    """Every run of a comparison-protocol row (all its worlds): per-frame ``metric`` in ``view``, blocks the
    world's test sequences, group the world."""
    out = []
    for _row, per in rows_of(res, table, base).items():
        for seed, x in sorted(per.items(), key=lambda kv: int(kv[0])):
            world = x.get("world", "kitti")
            out.append(S.Run(np.asarray(x[view]["per_frame"][metric]), np.asarray(res["worlds"][world]["sequences"]),
                             int(seed), world))
    return out


def _constant_of(res: dict, view: str, camera: str) -> dict[str, np.ndarray]:
    """Per world, the best constant's per-frame abs rel in ``view`` for ``camera``'s ground truth."""
    return {w: np.asarray(info["constants"][view][camera]["per_frame"]) for w, info in res.get("worlds", {}).items()
            if "constants" in info}


def _frame_runs(per_seed: dict, world_default: str = "") -> list[S.Run]:
    """The runs of a row evaluated by ``evaluate`` (``per_frame`` abs rel and sequence of every frame)."""
    return [S.Run(np.asarray(x["per_frame"]["abs_rel"]), np.asarray(x["per_frame"]["sequence"]), int(seed),
                  x.get("world", world_default))
            for seed, x in sorted(per_seed.items(), key=lambda kv: int(kv[0]))]


def render(res: dict) -> str:
    """docs/results.md from ``results.json``'s content (every number in it comes from ``res``; every reading
    from ``experiments/stats.py`` through ``experiments/reading.py``)."""
    p = res["pass"]
    seeds = ",".join(map(str, p["seeds"]))
    L = ["# Results: the paper's claims in miniature", "",
         f"Regenerate with `python experiments/reproduce.py --steps {p['steps']} --seeds {seeds} "
         f"--seed {p['data_seed']}{' --leave-one-out' if p.get('leave_one_out') else ''}` (this file and "
         "`results.json`, which holds every number below with every run's per-frame metrics, were written by it).",
         "",
         f"Setup: synthetic data from `urdn synth` (seed {p['data_seed']}; KITTI-like 384×128 and fisheye 256×192, "
         f"{p['sequences']} sequences × {p['frames']} frames), the `tiny` preset (ResNet-18, batch 4, Ranger with "
         f"one-cycle), {p['steps']} steps per run, training seeds {seeds}, {p['jobs']} run(s) at a time with "
         f"{p['threads']} torch thread(s) each, code stamp `{p['code_stamp']}`. Raw and rectified both train at "
         f"{P.TRAIN_SIZE[0]}×{P.TRAIN_SIZE[1]} ({P.TRAIN_SIZE[0] * P.TRAIN_SIZE[1]} pixels each: the same number of "
         "training pixels, not the paper's 608×224 against 640×192). No median scaling anywhere (scale from "
         "odometry). Tiny budgets: these numbers show trends, not the paper's absolute values.", "",
         "Statistics (`experiments/stats.py`): every comparison is the difference b − a of two rows' per-frame "
         f"abs rel on the same test frames, with a 95 % interval from a paired hierarchical bootstrap ({N_BOOT} "
         "draws): each draw resamples the test sequences (blocks: the frames of one drive are not independent) "
         "and the training seeds, both within each world, never across worlds. A claim *reproduces* only when "
         "its interval excludes zero (or, for a \"not worse\" claim, the margin "
         f"{MARGIN:.3f}) in the claimed direction, *contradicts* when it excludes it the other way, and is *not "
         "distinguishable* otherwise. With a few sequences and seeds the percentile bootstrap is narrower than a t "
         "interval with that few degrees of freedom would be (three test drives give ten distinct block draws a "
         "seed): an interval that only just excludes zero is a close call, not a finding. "
         "\"Learned\" means the row's interval against the best constant depth (the "
         "one depth that minimises abs rel on those frames) lies below zero.", "",
         f"CPU time of the pass: {p['cpu_seconds_train'] / 3600:.2f} h for its {p['runs_finished']} runs (the sum "
         "of every run's process CPU time — training with its DataLoader workers, and rendering a dataset where "
         "the run did — across every session that trained them, not wall time), plus "
         f"{p['cpu_seconds_eval'] / 60:.1f} min for evaluating them and writing this report.", ""]
    L += _table1(res) + _table2(res, "table2", "## 2. Ablation, cumulative (the paper's Table 2)")
    L += ["![tables](results_tables.png)", ""]
    if res.get("leave_one_out"):
        L += _table2(res, "leave_one_out", "### Leave-one-out (each term removed alone)")
    L += _curves(res) + _fisheye(res) + _many(res) + _deploy(res) + _fov(res) + _runs(res)
    return "\n".join(L) + "\n"


def _table1(res: dict) -> list[str]:
    t1, fl = res.get("table1", {}), res.get("floors")
    worlds = res.get("worlds", {})
    L = ["## 1. Raw distorted vs rectified, like for like (Table 1)", "",
         "Scored on camera-frame z (each camera's own frame) with pixel-centre rounding of the LiDAR points "
         "(`round(u)`, as `urdn synth` renders), 1e-3–80 m, against the simulated 64-beam LiDAR "
         "(`urdn_cli/evaluate/compare.py`; worlds: " + ", ".join(f"{w} {i['n_test_frames']} test frames in "
                                                               f"{_n(len(set(i['sequences'])), 'sequence')}"
                                                               for w, i in worlds.items()) + "). Views: **own** — "
         "each camera's full image, its own Garg crop; **shared** — only the LiDAR points both cameras see "
         "(nearest in both images, inside both crops). The floor is the perfect predictor's abs rel (the "
         "rendered dense z-depth): what the protocol itself costs; the best constant is the one depth that "
         "minimises abs rel on the frames.", "",
         "| view | floor raw | floor rectified | best constant raw / rectified | raw abs rel (mean; each run) | "
         "rectified abs rel (mean; each run) | raw − rectified [95 % interval] | raw not worse (margin "
         f"{MARGIN:.3f}) |", "| --- | --- | --- | --- | --- | --- | --- | --- |"]
    verdicts = []
    main = worlds.get("kitti") or next(iter(worlds.values()), {})  # the first world's constants and sizes
    for view in ("own", "shared"):
        a = comparison_runs(res, "table1", "rectified", view) if rows_of(res, "table1", "rectified") else []
        b = comparison_runs(res, "table1", "raw", view) if rows_of(res, "table1", "raw") else []
        f = fl[view] if fl else None
        fr = f"{f['raw']['abs_rel']:.3f}" if f else "–"
        fb = f"{f['rectified']['abs_rel']:.3f}" if f else "–"
        cons = main.get("constants", {}).get(view)
        cc = f"{cons['raw']['abs_rel']:.3f} / {cons['rectified']['abs_rel']:.3f}" if cons else "–"
        pairs = S.pair_runs(a, b)
        if pairs:
            d = S.paired_difference(pairs, N_BOOT)
            steps = res.get("pass", {}).get("steps")
            nl = R.like_for_like(main.get("points") if view == "own" else None, _resize(main), steps,
                                 main.get("train_frames"))
            verdicts += R.table1(d, view, MARGIN, nl)
            va, vb = [r.values.mean() for r in a], [r.values.mean() for r in b]
            L.append(f"| {view} | {fr} | {fb} | {cc} | {np.mean(vb):.3f}; {_vals(vb)} | {np.mean(va):.3f}; "
                     f"{_vals(va)} | {_interval(d)} | {S.verdict(d, 'b<=a', MARGIN)} |")
        else:
            L.append(f"| {view} | {fr} | {fb} | {cc} | {_vals([r.values.mean() for r in b]) or 'not run'} | "
                     f"{_vals([r.values.mean() for r in a]) or 'not run'} | – | – |")
    md2 = res.get("floors_monodepth2_defaults")
    if md2:
        L += ["", f"Under Monodepth2's defaults (KITTI's `round(u) − 1` pixels; LiDAR forward x for the rectified "
              f"camera, camera z for the raw one) the floors are {md2['raw']['abs_rel']:.3f} raw and "
              f"{md2['rectified']['abs_rel']:.3f} rectified: that protocol alone costs the rectified model "
              f"{md2['rectified']['abs_rel'] - md2['raw']['abs_rel']:+.3f} abs rel against the raw one."]
    L += ["", "All metrics, mean over the runs:", "", "| run | view | " + " | ".join(METRICS) + " |",
          "| --- | --- |" + " --- |" * len(METRICS)]
    for row in t1:
        for view in ("own", "shared"):
            m = {k: np.mean(seed_values(t1[row], view, k)) for k in METRICS}
            L.append(f"| {row} | {view} | " + " | ".join(f"{m[k]:.3f}" for k in METRICS) + " |")
    if fl:
        for view in ("own", "shared"):
            for cam in ("raw", "rectified"):
                L.append(f"| perfect predictor, {cam} | {view} | "
                         + " | ".join(f"{fl[view][cam][k]:.3f}" for k in METRICS) + " |")
    L += ["", "Reading:", "", *(verdicts or ["- Table 1: raw and rectified have not both finished."])]
    for base in ("raw", "rectified"):
        runs = comparison_runs(res, "table1", base, "own") if rows_of(res, "table1", base) else []
        const = _constant_of(res, "own", base)
        if runs and all(r.group in const for r in runs):
            d = S.versus_constant(runs, const, N_BOOT)
            L.append(R.against_constant(d, f"Learning, {base} (own view, test frames)"))
    return L + [""]


def _n(k: int, word: str) -> str:
    return f"{k} {word}{'' if k == 1 else 's'}"


def _resize(world: dict) -> dict | None:
    """(x, y) factors from each camera's native size to the training size."""
    sizes = world.get("sizes")
    if not sizes:
        return None
    return {c: (P.TRAIN_SIZE[0] / w, P.TRAIN_SIZE[1] / h) for c, (w, h) in sizes.items()}


def _table2(res: dict, table: str, title: str) -> list[str]:
    chain = P.cumulative_rows() if table == "table2" else [("full", "raw")] + [(n, n) for n, _ in P.LEAVE_ONE_OUT]
    chained = {row for _label, row in chain}
    extra = [(base_row(r), base_row(r)) for r in res.get(table, {}) if base_row(r) not in chained]
    rows = chain + list(dict.fromkeys(extra))
    L = [title, "", "Raw frames, own view of the comparison protocol (section 1); "
         + ("each row against the row above it (the cumulative chain), a row outside the chain against full."
            if table == "table2" else "each row against full."), "",
         "| run | abs rel (mean) | each run | against | difference [95 % interval] | seeds agreeing | reading |",
         "| --- | --- | --- | --- | --- | --- | --- |"]
    reading = []
    prev = None
    for label, row in rows:
        src = "table1" if row == "raw" else table
        runs = comparison_runs(res, src, row, "own") if rows_of(res, src, row) else []
        if not runs:
            L.append(f"| {label} | not run | | | | | |")
            prev = None if table == "table2" and row in chained else prev
            continue
        v = [r.values.mean() for r in runs]
        in_chain = table == "table2" and row in chained
        base_label, base_row_id = (prev if in_chain else ("full", "raw")) or (None, None)
        if label == "full" or base_row_id is None:
            L.append(f"| {label} | {np.mean(v):.3f} | {_vals(v)} | | | | |")
        else:
            src_b = "table1" if base_row_id == "raw" else table
            pairs = S.pair_runs(comparison_runs(res, src_b, base_row_id, "own"), runs)
            if not pairs:
                L.append(f"| {label} | {np.mean(v):.3f} | {_vals(v)} | {base_label} | no common seed | | |")
            else:
                d = S.paired_difference(pairs, N_BOOT)
                text, verdict = R.ablation(d, label, base_label)
                reading.append(text)
                L.append(f"| {label} | {np.mean(v):.3f} | {_vals(v)} | {base_label} | {_interval(d)} | "
                         f"{d.agree} of {d.seeds} | {verdict} |")
        if in_chain or label == "full":
            prev = (label, row)
    notes = []
    if table == "table2" and any(base_row(r) == "−BS equal CPU" for r in res.get(table, {})):
        steps = res.get("pass", {}).get("steps")
        notes = ["", "**−BS equal CPU** removes the backward sequence and trains "
                 + (f"{round(steps * P.EQUAL_CPU)} steps" if steps else "more steps")
                 + f" ({P.EQUAL_CPU}× the pass's: a full-model step costs that much more CPU than a −BS step), so it "
                 "is compared with full at equal CPU, not at equal steps."]
    return L + notes + ["", "Reading (a row reproduces the paper only when its interval against the row it is "
                        "compared with lies above zero):", "", *reading, ""]


def _spread(v: list[float]) -> str:
    s = max(v) - min(v) if len(v) > 1 else None
    return "–" if s is None else f"{s:.3f}"


def _curves(res: dict) -> list[str]:
    cur = res.get("curves") or {}
    if not cur:
        return []
    series = {f"{row}, seed {seed}": pts for row, per in cur.items() for seed, pts in sorted(per.items())}
    steps = sorted({p["step"] for pts in series.values() for p in pts})
    L = ["## Learning curves", "", "Validation abs rel (dense ground truth) every few steps, one seed each, so that "
         "a reader sees whether the pass's step count is near a plateau; the best constant's beside it.", "",
         "| step | " + " | ".join(series) + " | best constant |", "| --- |" + " --- |" * (len(series) + 1)]
    for st in steps:
        vals = []
        const = None
        for pts in series.values():
            hit = next((p for p in pts if p["step"] == st), None)
            vals.append("" if hit is None else f"{hit['abs_rel']:.3f}")
            if hit is not None and hit.get("best_constant_abs_rel") is not None:
                const = hit["best_constant_abs_rel"]
        L.append(f"| {st} | " + " | ".join(vals) + f" | {'' if const is None else f'{const:.3f}'} |")
    return L + [""]


FISHEYE_ROWS = {"fisheye": "190° fisheye, full-resolution loss (the paper's)",
                "fisheye native": "190° fisheye, each scale's loss at its own size (urdn's default for fisheye)",
                "fisheye near start": "190° fisheye, full-resolution loss, near-field start",
                "fisheye native near start": "190° fisheye, each scale's loss at its own size, near-field start"}
FISHEYE_PAIRS = (("fisheye", "fisheye native", "from the default start"),
                 ("fisheye near start", "fisheye native near start", "from the near-field start"))
"""(full-resolution row, native-size row, their start): the two losses compared from the same start."""


def _fisheye(res: dict) -> list[str]:
    fe = res.get("fisheye", {})
    L = ["## 3. The 190° fisheye (polynomial), distance along the ray", "",
         "Against the simulated LiDAR (distance along the ray, 40 m cap, pixel centres, no crop), each run's test "
         "frames against the best constant distance on the same frames.", "",
         "| run | LiDAR abs rel (mean; each seed) | best constant | run − constant [95 % interval] | learned |",
         "| --- | --- | --- | --- | --- |"]
    lines = []
    runs = {}
    for row in [*FISHEYE_ROWS, *(r for r in fe if r not in FISHEYE_ROWS)]:
        label = FISHEYE_ROWS.get(row, row)
        per = fe.get(row)
        if not per:
            L.append(f"| {label} | not run | | | |")
            continue
        runs[row] = _frame_runs(per, "fisheye")
        lid = [r.values.mean() for r in runs[row]]
        pairs = [S.Pair(np.asarray(x["per_frame"]["constant_abs_rel"]), r.values, r.blocks, r.seed, r.group)
                 for r, (_s, x) in zip(runs[row], sorted(per.items(), key=lambda kv: int(kv[0])), strict=True)]
        d = S.paired_difference(pairs, N_BOOT)
        L.append(f"| {label} | {np.mean(lid):.3f}; {_vals(lid)} | {d.a_mean:.3f} | {_interval(d)} | "
                 f"{R.learned(d)} |")
        lines.append(R.against_constant(d, f"{label}, seed {_seeds(per)}"))
        worse = [f"seed {p.seed} ({p.b.mean():.3f} against {p.a.mean():.3f})" for p in pairs
                 if p.b.mean() >= p.a.mean()]
        if worse:
            lines.append(f"  - Not below the constant on its own: {', '.join(worse)}; its LiDAR abs rel is reported "
                         "as measured, but it is not a learned model's (`docs/fisheye_basin.md`).")
    for full, native, start in FISHEYE_PAIRS:
        pairs = S.pair_runs(runs[full], runs[native]) if full in runs and native in runs else []
        if pairs:
            text, _v = R.claim(S.paired_difference(pairs, N_BOOT), "b<=a",
                               "each scale's loss at its own size trains the fisheye at least as well as the paper's "
                               "full-resolution loss", MARGIN, who="Claim (urdn's default, not the paper's)")
            lines.append(f"- LiDAR abs rel, {start}, each scale's loss at its own size − the full-resolution loss: "
                         f"{text}")
    return L + ["", *lines, ""]


def _own_cal(mc: dict) -> str | None:
    """The calibration of the one-calibration row (``one_calibration_lines``' choice: the first date's
    camera 02)."""
    if "one calibration" not in mc:
        return None
    keys = next(iter(mc["one calibration"].values()))["by_calibration"]
    return min((k for k in keys if k.endswith("image_02")), default=None)


def _cal_runs(per: dict, cal: str) -> tuple[list[S.Run], list[S.Pair]]:
    """A many-calibrations row's runs on ``cal``'s test frames, and each against that calibration's best
    constant on them."""
    runs, pairs = [], []
    for seed, x in sorted(per.items(), key=lambda kv: int(kv[0])):
        pf = x["per_frame"]
        sel = np.array([c == cal for c in pf["calibration"]])
        v = np.asarray(pf["abs_rel"], dtype=np.float64)[sel]
        blocks = np.asarray(pf["sequence"])[sel]
        # one group for every row: the first date (the one calibration's) is rendered the same in "many" and
        # "many_wide" (same data seed; only the later dates' focal lengths differ), so its frames pair
        runs.append(S.Run(v, blocks, int(seed), "own calibration"))
        pairs.append(S.Pair(np.asarray(pf["calibration_constant_abs_rel"], dtype=np.float64)[sel], v, blocks,
                            int(seed), x.get("world", "many")))
    return runs, pairs


def _many(res: dict) -> list[str]:
    mc = res.get("many", {})
    L = ["## 4. Several calibrations in one run against one calibration", "",
         "`urdn synth --dates 3 --stereo`: 3 dates × cameras 02 and 03, 4 drives per date, each its own raw "
         "calibration. **six calibrations**: one run on all six (mixed batches, each sample warped with its own "
         "calibration). **one calibration**: one run on the first date's camera 02 only (split "
         f"`{P.ONE_CALIBRATION_SPLIT}`), the same steps. Every run is scored on the whole test split (the fourth "
         "drive of each calibration), LiDAR through each frame's own calibration, Garg crop, Monodepth2's "
         "rounding; the best constant is the one depth that minimises abs rel on that calibration's test frames. "
         "**six equal frames**: the six calibrations with as many distinct training frames as the one calibration "
         f"has, spread over them (split `{P.SIX_EQUAL_SPLIT}`). **six wide**: six calibrations whose later dates' "
         "focal lengths differ by up to ±15 % (the others: ±3 %); its first date, the one calibration's, is rendered "
         "the same. The comparisons are on the one calibration's own test frames.", "",
         "| run | calibration | test images | abs rel (mean; each seed) | seed spread | best constant |",
         "| --- | --- | --- | --- | --- | --- |"]
    own_cal = _own_cal(mc)
    out = []
    rows = ["six calibrations", "one calibration", *(r for r in mc if r not in ("six calibrations", "one calibration"))]
    for row in rows:
        per = mc.get(row)
        if not per:
            L.append(f"| {row} | | | not run | | |")
            continue
        first = next(iter(per.values()))
        for cal, info in first["by_calibration"].items():
            if row == "one calibration" and cal != own_cal:
                continue  # its own test frames only; the others are calibrations it never trained on
            v = seed_values(per, "by_calibration", cal, "metrics", "abs_rel")
            c = (info.get("best_constant") or {}).get("abs_rel")
            L.append(f"| {row} | {cal} | {info['n_images']} | {np.mean(v):.3f}; {_vals(v)} | {_spread(v)} | "
                     f"{'' if c is None else f'{c:.3f}'} |")
        v = seed_values(per, "all", "abs_rel")
        if row != "one calibration":
            c = (first.get("best_constant") or {}).get("abs_rel")
            L.append(f"| {row} | **all** | | {np.mean(v):.3f}; {_vals(v)} | {_spread(v)} | "
                     f"{'' if c is None else f'{c:.3f}'} |")
        if own_cal is not None and own_cal in first["by_calibration"]:
            _runs_, pairs = _cal_runs(per, own_cal)
            out.append(R.against_constant(S.paired_difference(pairs, N_BOOT),
                                          f"{row}, seed {_seeds(per)}, on {own_cal}'s test frames"))
    if own_cal is not None:
        one, _ = _cal_runs(mc["one calibration"], own_cal)
        for row in rows:
            if row == "one calibration" or row not in mc:
                continue
            if own_cal not in next(iter(mc[row].values()))["by_calibration"]:
                continue
            pairs = S.pair_runs(one, _cal_runs(mc[row], own_cal)[0])
            if pairs:
                text, _v = R.claim(S.paired_difference(pairs, N_BOOT), "b<=a",
                                   "one network trained on several calibrations serves each of them as well as one "
                                   "trained on that calibration alone", MARGIN,
                                   who="Claim (the issue's, not the paper's)")
                out.append(f"- On {own_cal}'s test frames, {row} − one calibration: {text}")
    return L + ["", *out, ""]


def _deploy(res: dict) -> list[str]:
    dep = res.get("deployment")
    if not dep:
        return ["## 5. Deployment: focal length perturbed", "", "Not run (needs raw and rectified runs).", ""]
    seeds = res.get("deployment_seeds") or list(range(len(dep[0].get("raw_frames") or [])))
    L = ["## 5. Deployment: focal length perturbed, with and without rectification", "",
         "Frames of an unseen scene (seed +1000) rendered with fx, fy scaled by the factor below; dense "
         "ground truth (camera z). The raw model sees the raw frames as they are. The rectified model sees them "
         "rectified with the *nominal* calibration and is scored against the true depth of the point each "
         "rectified pixel really shows. The change from nominal is each pipeline's abs rel at that focal minus "
         "its own at the nominal focal, frame by frame (the same scene), with its 95 % interval; the level gap "
         "between the two pipelines is Table 1's question, not this one's.", "",
         "| focal | raw abs rel | rectified-by-nominal abs rel | raw change [95 % interval] | rectified change "
         "[95 % interval] | rectified − raw change |", "| --- | --- | --- | --- | --- | --- |"]
    nominal = next((r for r in dep if r["focal"] == 0), None)
    lines = []
    for r in dep:
        if nominal is None or r is nominal or "raw_frames" not in r:
            L.append(f"| {r['focal']:+.0%} | {r['raw']['abs_rel']:.3f} | {r['rectified']['abs_rel']:.3f} | | | |")
            continue
        blocks = np.asarray(r.get("sequences") or [0] * len(r["raw_frames"][0]))
        ch = {}
        for key in ("raw", "rectified"):
            ch[key] = S.paired_difference([S.Pair(np.asarray(a), np.asarray(b), blocks, s) for s, a, b in
                                           zip(seeds, nominal[f"{key}_frames"], r[f"{key}_frames"], strict=True)],
                                          N_BOOT)
        gap = S.paired_difference([S.Pair(np.asarray(rb) - np.asarray(ra), np.asarray(qb) - np.asarray(qa), blocks, s)
                                   for s, ra, rb, qa, qb in zip(seeds, nominal["raw_frames"], r["raw_frames"],
                                                                nominal["rectified_frames"], r["rectified_frames"],
                                                                strict=True)], N_BOOT)
        L.append(f"| {r['focal']:+.0%} | {r['raw']['abs_rel']:.3f} | {r['rectified']['abs_rel']:.3f} | "
                 f"{_interval(ch['raw'])} | {_interval(ch['rectified'])} | {_interval(gap)} |")
        lines.append(R.deployment(r["focal"], ch["raw"], ch["rectified"], gap))
    return L + ["", *lines, "", "![deployment](results_deployment.png)", ""]


def _fov(res: dict) -> list[str]:
    if not res.get("fov_cropped"):
        return []
    L = ["## 6. Share of the raw field of view that rectification crops away", "", "| camera | cropped |",
         "| --- | --- |"]
    return L + [f"| {k} | {v:.1%} |" for k, v in res["fov_cropped"]] + [""]


def _runs(res: dict) -> list[str]:
    L = ["## Runs", "", "CPU s: the run's process CPU time over every session that trained it; wall s: the wall time "
         "of the last process that trained it (a resumed run's last part only; earlier passes ran these runs beside "
         "other work, so wall time is no measure of the run). Code stamp: the training sources the run's process "
         "saw (`experiments/plan.py: code_stamp`).", "",
         "| row | seed | world | steps | CPU s | wall s | skipped steps | key | code stamp |",
         "| --- | --- | --- | --- | --- | --- | --- | --- | --- |"]
    for r in sorted(res["runs"], key=lambda r: (r["row"], r["seed"])):
        L.append(f"| {r['row']} | {r['seed']} | {r.get('world', '')} | {r['steps']} | {r['cpu_seconds']:.0f} | "
                 f"{r['wall_seconds']:.0f} | {r.get('skipped_steps') or 0} | `{r['key']}` | "
                 f"`{r.get('code_stamp') or ''}` |")
    short = sorted({f"{r['row']} seed {r['seed']} ({r['steps']})" for r in res["runs"]
                    if r["steps"] != res.get("pass", {}).get("steps", r["steps"])})
    if short:
        L += ["", f"**Not every run trained the pass's {res['pass']['steps']} steps:** {', '.join(short)}."]
    return L + [""]


def plots(docs: Path, res: dict) -> list[str]:
    """``results_tables.png`` (Table 1, both views with their floors; Table 2) and
    ``results_deployment.png`` (the focal-error curves); every seed as a dot or a band."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 2, figsize=(10, 3.8))
    ax = axes[0]
    t1 = res.get("table1", {})
    for i, view in enumerate(("own", "shared")):
        for j, row in enumerate(("raw", "rectified")):
            if row not in t1:
                continue
            v = seed_values(t1[row], view, "abs_rel")
            x = i * 3 + j
            ax.bar(x, np.mean(v), color=("tab:blue", "tab:orange")[j], alpha=0.7, label=row if i == 0 else None)
            ax.plot([x] * len(v), v, "k.")
            if res.get("floors"):
                ax.plot([x - 0.4, x + 0.4], [res["floors"][view][row]["abs_rel"]] * 2, "k--", lw=1)
    ax.set_xticks([0.5, 3.5], ["own view", "shared points"])
    ax.set_ylabel("abs rel (bars: mean, dots: seeds, dashes: floor)")
    ax.set_title("Table 1, like for like")
    if t1:
        ax.legend()
    ax = axes[1]
    names = [(lab, row) for lab, row in P.cumulative_rows()
             if (row == "raw" and "raw" in t1) or row in res.get("table2", {})]
    for y, (_lab, row) in enumerate(names):
        per = t1["raw"] if row == "raw" else res["table2"][row]
        v = seed_values(per, "own", "abs_rel")
        ax.barh(y, np.mean(v), color="tab:blue", alpha=0.7)
        ax.plot(v, [y] * len(v), "k.")
    ax.set_yticks(range(len(names)), [n for n, _ in names])
    ax.invert_yaxis()
    ax.set_xlabel("abs rel, own view")
    ax.set_title("Table 2, cumulative")
    for a in axes:
        a.grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig(docs / "results_tables.png", dpi=100)
    plt.close(fig)
    fig, ax = plt.subplots(figsize=(6, 3.6))
    dep = res.get("deployment") or []
    if dep:
        f = [100 * r["focal"] for r in dep]
        for key, style in (("raw", "o-"), ("rectified", "s--")):
            line, = ax.plot(f, [r[key]["abs_rel"] for r in dep], style, label=key)
            ax.fill_between(f, [min(r[f"{key}_seeds"]) for r in dep], [max(r[f"{key}_seeds"]) for r in dep],
                            color=line.get_color(), alpha=0.15)
        ax.legend()
    ax.set_xlabel("focal length error (%)")
    ax.set_ylabel("abs rel")
    ax.set_title("Deployment (band: seeds)")
    ax.grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig(docs / "results_deployment.png", dpi=100)
    plt.close(fig)
    return ["results_tables.png", "results_deployment.png"]


def parse_seeds(text: str) -> list[int]:
    """``"0,1,2"`` -> ``[0, 1, 2]`` (sorted); a repeated or negative seed is refused."""
    try:
        seeds = [int(v) for v in text.split(",") if v.strip()]
    except ValueError:
        raise ValueError(f"--seeds expects comma-separated integers, got {text!r}") from None
    if not seeds:
        raise ValueError("--seeds names no seed")
    if len(set(seeds)) != len(seeds):
        raise ValueError(f"--seeds {text}: a seed is repeated (each seed is one training run of every row)")
    if min(seeds) < 0:
        raise ValueError(f"--seeds {text}: seeds are non-negative integers")
    return sorted(seeds)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--steps", type=int, default=500, help="training steps of every run")
    ap.add_argument("--seeds", default="0,1,2",
                    help="comma-separated training seeds; a row trains the first plan.SEEDS[row] of them (default 2)")
    ap.add_argument("--seed", type=int, default=0, help="seed of the rendered datasets (kitti_w1: the next one)")
    ap.add_argument("--sequences", type=int, default=8)
    ap.add_argument("--test-sequences", type=int, default=3, help="whole test drives of the kitti and fisheye data")
    ap.add_argument("--frames", type=int, default=30)
    ap.add_argument("--world", choices=("rich", "static"), default="rich",
                    help="rich: moving cars and noisy odometry (plan.WORLD); static: the earlier passes' world")
    ap.add_argument("--rows", default="", help=f"comma-separated subset of rows ({', '.join(P.ROWS)})")
    ap.add_argument("--leave-one-out", action="store_true", help="also the leave-one-out ablation rows")
    ap.add_argument("--jobs", type=int, default=2, help="training runs in parallel (one process each)")
    ap.add_argument("--threads", type=int, default=1, help="torch threads per training process")
    ap.add_argument("--no-train", action="store_true", help="report the finished runs only")
    ap.add_argument("--cpu-per-run", default="1000,2200",
                    help="CPU seconds of one run (low,high) for the printed estimate (a 500-step run: 1000–2200)")
    ap.add_argument("--out", type=Path, default=ROOT / "runs" / "reproduce")
    ap.add_argument("--docs", type=Path, default=ROOT / "docs")
    a = ap.parse_args(argv)
    try:
        seeds = parse_seeds(a.seeds)
    except ValueError as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    rows = [r.strip() for r in a.rows.split(",") if r.strip()] or None
    try:
        runs = P.plan(seeds, a.steps, rows, a.leave_one_out)
    except ValueError as e:
        flag = "--steps" if "step count" in str(e) else "--seeds" if "seeds" in str(e) else "--rows"
        print(f"error: {flag}: {e}", file=sys.stderr)
        return 2
    if a.sequences < 3 or not 1 <= a.test_sequences <= a.sequences - 2 or a.frames < 3:
        print(f"error: --sequences {a.sequences}, --test-sequences {a.test_sequences}, --frames {a.frames}: need at "
              "least 3 sequences of 3 frames, one to train and one to validate besides the test drives",
              file=sys.stderr)
        return 2
    out = a.out.resolve()
    specs = P.datasets(a.seed, a.sequences, a.frames, a.test_sequences,
                       P.WORLD if a.world == "rich" else P.STATIC_WORLD)
    stamp = P.code_stamp()
    if a.no_train:
        problem = foreign_stamps(out, jobs_for(runs, specs, out, a.threads, quiet=True), stamp)
        if problem:
            print(f"error: {out}: {problem}", file=sys.stderr)
            return 2
    out.mkdir(parents=True, exist_ok=True)
    c_start, c_self = cpu_seconds(), cpu_seconds(children=False)
    jobs = jobs_for(runs, specs, out, a.threads)
    accepted = {stamp}
    if not a.no_train:
        old = [j for j in jobs if stale(Path(j["folder"]), j["key"], stamp, j.get("adopted", False))]
        if old:
            log(f"{len(old)} finished run(s) of other code: checking their first {VERIFY_STEPS} steps")
            accepted |= {s for s in in_pool(_guarded(_verify_job), old, a.jobs) if s}
    todo = [j for j in jobs if finished(Path(j["folder"]), j["key"], accepted) is None]
    lo, hi = (float(x) for x in a.cpu_per_run.split(","))
    log(f"plan: {len(jobs)} runs ({len(jobs) - len(todo)} finished with code stamp {stamp}, {len(todo)} to train); "
        f"estimated CPU {len(todo) * lo / 3600:.1f}–{len(todo) * hi / 3600:.1f} h for those at {lo:.0f}–{hi:.0f} s "
        f"each, ~{len(todo) * (lo + hi) / 2 / max(a.jobs, 1) / 3600:.1f} h wall on {a.jobs} free cores")
    for j in todo:
        log(f"  to train: {j['run']['row']} seed {j['run']['seed']} ({Path(j['folder']).name})")
    trained = [] if a.no_train else [s for s in in_pool(_guarded(_train_job), todo, a.jobs) if s]
    stamps = {*accepted, P.code_stamp(), *(s["code_stamp"] for s in trained)}
    if len(stamps) > 1:
        log(f"note: the training code changed during the pass (stamps {', '.join(sorted(stamps))}); each run "
            "records the stamp its own process saw")
    res = evaluate_pass(out, specs, jobs, stamps)
    n_done = len(res["runs"])
    complete = n_done == len(jobs)
    res["pass"] = {"steps": a.steps, "seeds": seeds, "data_seed": a.seed, "sequences": a.sequences,
                   "test_sequences": a.test_sequences, "world": P.WORLD if a.world == "rich" else P.STATIC_WORLD,
                   "frames": a.frames, "jobs": a.jobs, "threads": a.threads, "code_stamp": stamp,
                   "leave_one_out": a.leave_one_out, "rows": [r.row for r in runs],
                   "runs_total": len(jobs), "runs_finished": n_done, "complete": complete,
                   "cpu_seconds_train": float(sum((r["cpu_seconds"] or 0) + (r.get("data_cpu_seconds") or 0)
                                                  for r in res["runs"])),
                   "cpu_seconds_eval": cpu_seconds(children=False) - c_self,
                   "cpu_seconds_this_invocation": cpu_seconds() - c_start,
                   "cpu_seconds_unfinished": unfinished_cpu(jobs, {r["folder"] for r in res["runs"]})}
    docs = a.docs if complete else out
    docs.mkdir(parents=True, exist_ok=True)
    name = "results" if complete else "results_partial"
    write_text_atomic(docs / f"{name}.json", json.dumps(res, indent=1, default=str) + "\n")
    if complete:
        plots(docs, res)
    write_text_atomic(docs / f"{name}.md", render(res))
    log(f"{n_done} of {len(jobs)} runs finished ({res['pass']['cpu_seconds_train'] / 3600:.2f} h CPU; "
        f"{res['pass']['cpu_seconds_unfinished'] / 3600:.2f} h more in unfinished runs); "
        f"wrote {docs / (name + '.md')}")
    return 0


if __name__ == "__main__":
    os.environ.setdefault("PYTHONPATH", str(ROOT))
    sys.exit(main())
