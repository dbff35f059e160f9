"""The run list of ``experiments/reproduce.py``: datasets, rows, seeds, the order they train in, and the
key that identifies a finished run (its full resolved config, its dataset, and a stamp of the code that
affects training).

Pure functions over frozen specs; nothing here trains or renders.
"""

from __future__ import annotations

import hashlib
import json
from dataclasses import asdict, dataclass, field
from pathlib import Path


def repo_root(start: Path) -> Path:
    """The first folder at or above ``start`` that holds the ``urdn_cli`` package (the pass can run from
    a copy of these scripts, e.g. under ``runs/``, and still stamps the checkout's code)."""
    for d in (start, *start.parents):
        if (d / "urdn_cli" / "__init__.py").is_file():
            return d
    return start.parent


ROOT = repo_root(Path(__file__).resolve().parent)

KITTI_RENDER = (384, 128)
FISHEYE_RENDER = (256, 192)
TRAIN_SIZE = (224, 64)
"""Raw and rectified train at the same size, 224×64 = 14336 pixels each (the raw 384×128 frames and the
rectified 343×94 ones are both resized to it), instead of each camera's own aspect (192×64 against
224×64)."""

BS, SR, CS = ("ablation.backward_sequence=false", "ablation.super_resolution=false",
              "ablation.cross_sequence=false")
CUMULATIVE = (("full", ()), ("−BS", (BS,)), ("−BS −SR", (BS, SR)), ("−BS −SR −CSDCL", (BS, SR, CS)))
"""The paper's Table 2: each row removes one more term (BS backward sequence, SR super-resolution,
CSDCL cross-sequence depth consistency loss)."""
LEAVE_ONE_OUT = (("no backward sequence", (BS,)), ("no super-resolution", (SR,)),
                 ("no cross-sequence consistency", (CS,)))

ONE_CALIBRATION_SPLIT = "one_calibration"
"""Split written into the many-calibrations datasets: the lines of their first date's camera 02 only."""


WORLD = dict(dynamic=True, cars=3, speed_noise=0.1, speed_bias=0.01, stamp_noise=0.001)
"""The pass's world (``urdn synth`` options; ``data/synthetic/writer.py``): three moving cars (two oncoming, one
ahead in the ego lane at the ego's mean speed: the case auto-masking exists for), and odometry as a real
signal records it:

- ``speed_noise`` 0.1 m/s (σ, every record): a CAN wheel-speed signal's resolution and jitter, about seven
  times an OXTS RT3003's specified 0.05 km/h (0.014 m/s): the worse of the two signals the paper's datasets
  use (KITTI's OXTS, WoodScape's CAN);
- ``speed_bias`` 1 % (σ, one per sequence): a wheel-speed scale error (tyre radius with load, pressure and
  wear moves by about 1 %); it scales every metric translation of a sequence, so depth scale follows it;
- ``stamp_noise`` 1 ms (σ, every timestamp): software timestamping of frames and records on a logging PC
  (KITTI's own image timestamps scatter by a few ms around the 10 Hz grid)."""
STATIC_WORLD = dict(dynamic=False, cars=1, speed_noise=0.0, speed_bias=0.0, stamp_noise=0.0)
"""The world of the earlier passes (kept for comparison: ``--world static``)."""


@dataclass(frozen=True)
class DataSpec:
    """A synthetic dataset of the pass (``urdn synth`` options)."""

    name: str
    preset: str  # urdn synth --camera
    size: tuple[int, int]
    sequences: int
    frames: int
    seed: int
    dates: int = 1
    stereo: bool = False
    lidar_step: float = 0.72
    test_sequences: int | None = None
    focal_spread: float = 0.03
    dynamic: bool = False
    cars: int = 1
    speed_noise: float = 0.0
    speed_bias: float = 0.0
    stamp_noise: float = 0.0

    def folder(self, out: Path) -> Path:
        return Path(out) / "data" / self.name

    def synth_options(self) -> dict:
        """The ``SynthOptions`` fields this spec sets (besides ``out``, ``overwrite`` and ``threads``)."""
        return dict(camera=self.preset, size=self.size, sequences=self.sequences, frames=self.frames, seed=self.seed,
                    dates=self.dates, stereo=self.stereo, lidar_azimuth_step=self.lidar_step,
                    test_sequences=self.test_sequences, focal_spread=self.focal_spread, dynamic=self.dynamic,
                    cars=self.cars, speed_noise=self.speed_noise, speed_bias=self.speed_bias,
                    stamp_noise=self.stamp_noise)


@dataclass(frozen=True)
class RunSpec:
    """One training run: a table row trained with one seed.

    ``row``: the row's id; ``data``: a ``DataSpec`` name; ``sets``: ``--set`` items on top of the
    ``tiny`` preset (the seed and the step count are added by ``settings``)."""

    row: str
    data: str
    sets: tuple[str, ...]
    seed: int
    steps: int
    split: str = "eigen"
    table: str = field(default="", compare=False)
    epochs: int = 0
    """``optim.epochs`` when not the preset's (0): set where the preset's epochs would end the run before
    ``steps`` (a small split), so that the step count governs."""

    def settings(self) -> list[str]:
        """Every ``--set`` item of the run (paths excluded: they are the pass's own)."""
        # log_every=1: metrics.jsonl holds every step's losses, so a later pass can check that new code
        # still trains a finished run's first steps bit for bit
        return [f"optim.max_steps={self.steps}", f"run.seed={self.seed}", "run.sample_every=100000", "run.log_every=1",
                f"data.split={self.split}", *((f"optim.epochs={self.epochs}",) if self.epochs else ()), *self.sets]


def datasets(data_seed: int = 0, sequences: int = 8, frames: int = 30, test_sequences: int = 3,
             world: dict | None = None) -> dict[str, DataSpec]:
    """The pass's datasets by name: ``kitti`` and ``kitti_w1`` (a second world: the next data seed) with
    ``test_sequences`` whole test drives each, ``fisheye``, ``many`` (3 dates × cameras 02 and 03, 4 drives a
    date, one of them test) and ``many_wide`` (the same with each later date's focal length ±15 %)."""
    w = WORLD if world is None else world
    specs = [DataSpec("kitti", "kitti", KITTI_RENDER, sequences, frames, data_seed, test_sequences=test_sequences, **w),
             DataSpec("kitti_w1", "kitti", KITTI_RENDER, sequences, frames, data_seed + 1,
                      test_sequences=test_sequences, **w),
             DataSpec("fisheye", "woodscape_fv", FISHEYE_RENDER, sequences, frames, data_seed,
                      test_sequences=test_sequences, **w),
             # many_calibrations.py's dataset: 3 dates × cameras 02 and 03, 4 drives per date
             DataSpec("many", "kitti", KITTI_RENDER, 4, 20, data_seed, dates=3, stereo=True, lidar_step=0.18, **w),
             DataSpec("many_wide", "kitti", KITTI_RENDER, 4, 20, data_seed, dates=3, stereo=True, lidar_step=0.18,
                      focal_spread=0.15, **w)]
    return {s.name: s for s in specs}


SIZE = f"data.size={TRAIN_SIZE[0]}x{TRAIN_SIZE[1]}"
SIX_EQUAL_SPLIT = "six_equal"
"""Split of the many-calibrations datasets: as many training lines as ``one_calibration`` has, spread evenly
over the six calibrations (equal distinct training frames); validation and test as ``eigen``."""
EQUAL_CPU = 1.274
"""CPU of a full-model step over a −BS step at 224×64 (1 thread): 1645 s against 1291 s for 500 steps, the means
of the two-seed pass of 2026-12-17 (docs/results.json of that pass: raw 1598/1692 s, −BS 1291/1292 s). The
"−BS equal CPU" row trains 500 × this many steps, so it spends the full model's CPU."""
NEAR_START = 2.0
"""metres: the fisheye rows' near-field start (``model.init_depth``)."""
CURVE_STEPS = 2000
CURVE_EVERY = 50

ROWS: dict[str, tuple[str, str, tuple[str, ...], str]] = {
    # row id: (table, dataset, sets, split)
    "raw": ("table1", "kitti", (SIZE,), "eigen"),
    "rectified": ("table1", "kitti", (SIZE, "data.raw=false"), "eigen"),
    "raw w1": ("table1", "kitti_w1", (SIZE,), "eigen"),
    "rectified w1": ("table1", "kitti_w1", (SIZE, "data.raw=false"), "eigen"),
    **{name: ("table2", "kitti", (SIZE, *sets), "eigen") for name, sets in CUMULATIVE if name != "full"},
    "−BS equal CPU": ("table2", "kitti", (SIZE, BS), "eigen"),
    "fisheye": ("fisheye", "fisheye", ("loss.resolution=full",), "eigen"),
    "fisheye native": ("fisheye", "fisheye", ("loss.resolution=native",), "eigen"),
    # the same two losses from a near-field start (model.init_depth, the default start is 10 m): a front fisheye
    # 0.66 m above the road sees most of its pixels within 2 m, where a 10 m start gets almost no gradient at
    # full resolution (docs/fisheye_basin.md); the pair at each start separates the loss from the start
    "fisheye near start": ("fisheye", "fisheye", ("loss.resolution=full", f"model.init_depth={NEAR_START}"), "eigen"),
    "fisheye native near start": ("fisheye", "fisheye", ("loss.resolution=native", f"model.init_depth={NEAR_START}"),
                                  "eigen"),
    "six calibrations": ("many", "many", (SIZE,), "eigen"),
    "one calibration": ("many", "many", (SIZE,), ONE_CALIBRATION_SPLIT),
    "six equal frames": ("many", "many", (SIZE,), SIX_EQUAL_SPLIT),
    "six wide": ("many", "many_wide", (SIZE,), "eigen"),
    "curve raw": ("curve", "kitti", (SIZE, f"run.val_every_steps={CURVE_EVERY}"), "eigen"),
    "curve rectified": ("curve", "kitti", (SIZE, "data.raw=false", f"run.val_every_steps={CURVE_EVERY}"), "eigen"),
    **{name: ("leave_one_out", "kitti", (SIZE, *sets), "eigen") for name, sets in LEAVE_ONE_OUT},
}
"""Every row the pass can train. Table 2's ``full`` row is the ``raw`` run; table 1's rows are trained in
two worlds (``kitti``, ``kitti_w1``)."""

SEEDS = {"raw": 3, "rectified": 3, "−BS": 3, "curve raw": 1, "curve rectified": 1}
"""Training seeds per row (the first ``n`` of the pass's seeds); every other row trains the first two."""
DEFAULT_SEEDS = 2

STEPS = {"−BS equal CPU": lambda steps: round(steps * EQUAL_CPU), "curve raw": lambda steps: CURVE_STEPS,
         "curve rectified": lambda steps: CURVE_STEPS}
"""Rows whose step count is not the pass's."""

STEPS_GOVERN = frozenset({"one calibration", "six equal frames"})
"""Rows whose split is too small for the ``tiny`` preset's 40 epochs to reach the pass's steps (the one
calibration's 36 training samples are 9 batches an epoch: 360 steps): they train with ``optim.epochs`` equal
to the step count (an epoch has at least one step), so that every row of a comparison trains the same steps.
The curves too (2000 steps are more than 40 epochs of their split)."""

PRIORITY = (("raw", "rectified"), ("−BS",), ("raw w1", "rectified w1"), ("fisheye", "fisheye native"),
            ("six calibrations", "one calibration"), ("−BS −SR",), ("−BS −SR −CSDCL",), ("−BS equal CPU",),
            ("six equal frames", "six wide"), ("fisheye near start", "fisheye native near start"),
            ("curve raw", "curve rectified"),
            ("no backward sequence",), ("no super-resolution",), ("no cross-sequence consistency",))
"""Training order: groups first to last; inside a group seed by seed (so that the seeds of the most
informative rows, raw and rectified like for like, finish first)."""


def seeds_of(row: str, seeds: list[int]) -> list[int]:
    """The seeds ``row`` trains with: the first ``SEEDS[row]`` (default ``DEFAULT_SEEDS``) of ``seeds``."""
    return sorted(seeds)[:SEEDS.get(row, DEFAULT_SEEDS)]


def cumulative_rows() -> list[tuple[str, str]]:
    """Table 2 as the paper has it: (label, run row) — ``full`` is the raw run."""
    return [(name, "raw" if name == "full" else name) for name, _sets in CUMULATIVE]


def plan(seeds: list[int], steps: int, rows: list[str] | None = None, leave_one_out: bool = False) -> list[RunSpec]:
    """Every run of the pass in training order. ``rows``: a subset of ``ROWS`` (default: all but the
    leave-one-out rows, which ``leave_one_out`` adds). ``seeds``: distinct, each row trains ``seeds_of`` them.
    ValueError for an unknown row, repeated seeds or a step count below 1."""
    if rows is None:
        rows = [r for r, v in ROWS.items() if v[0] != "leave_one_out" or leave_one_out]
    unknown = [r for r in rows if r not in ROWS]
    if unknown:
        raise ValueError(f"unknown row(s) {', '.join(unknown)}; the rows are {', '.join(ROWS)}")
    if len(set(seeds)) != len(seeds) or not seeds:
        raise ValueError(f"the seeds must be distinct and at least one, got {','.join(map(str, seeds))}")
    if steps < 1:
        raise ValueError(f"the step count must be at least 1, got {steps}")
    out = []
    for group in PRIORITY:
        for seed in sorted(seeds):
            for r in group:
                if r in rows and seed in seeds_of(r, seeds):
                    table, data, sets, split = ROWS[r]
                    n = STEPS[r](steps) if r in STEPS else steps
                    out.append(RunSpec(r, data, sets, seed, n, split, table,
                                       epochs=n if r in STEPS_GOVERN or r in STEPS else 0))
    return out


def code_stamp(root: Path = ROOT) -> str:
    """sha256 (16 hex) of every source file that can change what a training run computes: the package
    less its command line (``cli/``), its evaluation (``evaluate/``) and the demo driver."""
    pkg = Path(root) / "urdn_cli"
    h = hashlib.sha256()
    for p in sorted(pkg.rglob("*.py")):
        rel = p.relative_to(pkg).as_posix()
        if rel.startswith(("cli/", "evaluate/")) or rel in ("demo.py", "workspace.py"):
            continue
        h.update(rel.encode() + b"\0" + p.read_bytes() + b"\0")
    return h.hexdigest()[:16]


def run_key(config: dict, data: DataSpec) -> str:
    """sha256 (16 hex) of a run's resolved config (``TrainConfig.to_dict()``, its folder paths left out)
    and its dataset's options."""
    cfg = json.loads(json.dumps(config, default=str))
    for k in ("root", "luts"):
        cfg.get("data", {}).pop(k, None)
    blob = json.dumps({"config": cfg, "data": asdict(data)}, sort_keys=True, default=str)
    return hashlib.sha256(blob.encode()).hexdigest()[:16]


def run_folder(out: Path, run: RunSpec, key: str) -> Path:
    """``OUT/train/<row>-s<seed>-<key>``: a changed config trains in a new folder."""
    slug = "".join(c if c.isalnum() else "_" for c in run.row).strip("_") or "run"
    return Path(out) / "train" / f"{slug}-s{run.seed}-{key}"
