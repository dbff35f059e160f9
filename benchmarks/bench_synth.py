"""Speed of `urdn synth` against the renderer of commit ``BASELINE`` (``python benchmarks/bench_synth.py``).

Two jobs, each the whole ``synthesize`` call (rendering, dense ground truth, LiDAR, every file written):

- the KITTI layout at 608×224: raw (extract) and rectified (sync) frames, a 0.09° LiDAR sweep per instant;
- the WoodScape layout, FV camera at 640×483, with its LiDAR.

The baseline is the package as it was at ``BASELINE`` (taken from git history with ``git archive``), run
as ``urdn synth`` ran it then (``--threads 1``); the current one runs with its default thread count (the
cores this process may use). Each run is a fresh subprocess; baseline and current alternate, job by job,
so that a change in the machine's load hits both. Prints frames per second (wall clock and per CPU
second) for every run, and the ratios' median with their spread (min..max over the repeats).

60 frames a run by default (``--frames``), the sync frames of ``urdn synth``'s default dataset (3 × 20):
a run also pays a fixed start, for the current renderer importing numba and loading its compiled
kernels (about a second), which weighs more in short runs (at 24 frames the ratios were 3.5× and 3.8×
where 60 gave 4.3× and 4.8×; at 6, a third of the current run). Compile the kernels once before timing
(any ``urdn synth`` does; they are cached on disk).
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import statistics
import subprocess
import sys
import tarfile
import tempfile
from pathlib import Path

BASELINE = "40fb0c2"  # the renderer before issue 18 (tile-culled caster, one thread)
REPO = Path(__file__).resolve().parents[1]

JOBS = {
    "kitti 608x224": dict(camera="kitti", size=(608, 224)),
    "woodscape FV 640x483": dict(camera="woodscape_fv", size=(640, 483)),
}

RUN = r"""
import json, sys, time, tempfile, shutil
from pathlib import Path
sys.path.insert(0, sys.argv[1])
from urdn_cli.data.synthetic.writer import SynthOptions, synthesize
job = json.loads(sys.argv[2])
tmp = Path(tempfile.mkdtemp())
try:
    opts = SynthOptions(out=tmp / "d", camera=job["camera"], size=tuple(job["size"]), sequences=1,
                        frames=job["frames"], seed=job["seed"], threads=job["threads"])
    w0, c0 = time.perf_counter(), time.process_time()
    s = synthesize(opts)
    wall, cpu = time.perf_counter() - w0, time.process_time() - c0
finally:
    shutil.rmtree(tmp, ignore_errors=True)
print(json.dumps({"wall": wall, "cpu": cpu, "rendered": s["rendered"], "frames": job["frames"]}))
"""


def baseline_tree(dest: Path) -> Path:
    """``urdn_cli`` as it was at ``BASELINE``, unpacked under ``dest``."""
    tar = dest / "baseline.tar"
    with open(tar, "wb") as f:
        subprocess.run(["git", "-C", str(REPO), "archive", BASELINE, "urdn_cli"], stdout=f, check=True)
    with tarfile.open(tar) as t:
        t.extractall(dest / "baseline", filter="data")
    return dest / "baseline"


def run(tree: Path, job: dict) -> dict:
    env = {**os.environ, "PYTHONPATH": str(tree)}
    out = subprocess.run([sys.executable, "-c", RUN, str(tree), json.dumps(job)], capture_output=True, text=True,
                         env=env, check=True, cwd=tempfile.gettempdir())
    return json.loads(out.stdout.strip().splitlines()[-1])


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--frames", type=int, default=60, help="frames per run (KITTI: sync frames)")
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--threads", type=int, default=None, help="current renderer's threads (default: all cores)")
    a = ap.parse_args()
    sys.path.insert(0, str(REPO))
    from urdn_cli.data.synthetic.parallel import default_threads

    threads = a.threads or default_threads()
    print(f"urdn synth benchmark: baseline {BASELINE} (1 thread) vs the working tree ({threads} threads); "
          f"{a.frames} frames per run, {a.repeats} repeats, {os.cpu_count()} cores, "
          f"load average at start {os.getloadavg()[0]:.2f}")
    tmp = Path(tempfile.mkdtemp())
    try:
        trees = {"baseline": (baseline_tree(tmp), 1), "current": (REPO, threads)}
        ratios: dict[str, list[float]] = {name: [] for name in JOBS}
        for rep in range(a.repeats):
            for name, job in JOBS.items():
                res = {}
                for which, (tree, n) in trees.items():
                    res[which] = r = run(tree, {**job, "frames": a.frames, "seed": rep, "threads": n})
                    print(f"  [{rep + 1}] {name:22s} {which:8s}: {r['frames'] / r['wall']:6.2f} frames/s wall "
                          f"({r['rendered']} images, {r['wall']:.1f} s), {r['frames'] / r['cpu']:6.2f} per CPU-s")
                ratios[name].append(res["baseline"]["wall"] / res["current"]["wall"])
        print(f"load average at the end {os.getloadavg()[0]:.2f}")
        for name, rs in ratios.items():
            print(f"{name}: current / baseline frames per second x{statistics.median(rs):.2f} "
                  f"(spread x{min(rs):.2f} .. x{max(rs):.2f} over {len(rs)} interleaved pairs)")
    finally:
        shutil.rmtree(tmp, ignore_errors=True)


if __name__ == "__main__":
    main()
