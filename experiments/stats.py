"""Paired comparison of two rows from their per-frame metrics: the difference b − a with a hierarchical
bootstrap interval, and the verdict on a claim about it.

The data: a row trained with several seeds, possibly in several worlds (``group``: a dataset), each run
scored frame by frame on its world's test set. A ``Pair`` is one replicate: the same test frames scored
by a run of row a and the run of row b with the same seed, with each frame's block (its sequence: the
frames of one sequence share the scene, so they are not independent draws).

The estimate: each replicate's mean over its frames of d = b − a (Monodepth2 averages per image), then
the mean over the replicates (every replicate, of every group, weighs the same).

The interval (``paired_difference``): a two-stage (hierarchical) percentile bootstrap. Each draw,
independently in every group,

1. resamples the group's sequence blocks with replacement (as many as it has; one draw for the whole
   group, shared by its seeds: they are scored on the same test frames, so the test set's variance is
   common to them) — a replicate's mean is then its frame mean under those block weights;
2. resamples the group's seeds with replacement (as many as it has);

and takes the mean over the drawn replicates of every group. Groups are never mixed: the worlds are
fixed, not drawn. The ``level`` interval is the percentile interval of ``n_boot`` draws; ``p`` is the
two-sided bootstrap p-value of "no difference", 2·min(P*(d ≤ 0), P*(d ≥ 0)) capped at 1 (0 lies outside
the interval about when p < 1 − level). Identical rows give exactly [0, 0]; one seed carries no seed
variance and one block per group no test-set variance by blocks: a group with a single block resamples
its frames as if independent instead (``Difference.frames_iid``: the interval is then too narrow for
correlated frames, and the reading says so).

``versus_constant`` compares a row with a fixed per-frame reference (the best constant depth's per-frame
abs rel on the same frames): the reference has no seed, so only the row's seeds and the blocks vary.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np

CLAIMS = ("b<a", "b>a", "b<=a", "b>=a")
"""``b<a``: b is lower (better, for an error metric); ``b>a``: b is higher; ``b<=a``: b is not higher than
a by more than ``margin`` (non-inferiority of b for an error metric); ``b>=a``: b is not lower by more
than ``margin``."""
VERDICTS = ("reproduces", "not distinguishable", "contradicts")


@dataclass(frozen=True)
class Pair:
    """One replicate: the same test frames scored by row a and row b.

    ``a``, ``b``: (N,) per-frame metric (e.g. abs_rel of each test frame); ``blocks``: (N,) each frame's
    block label (its sequence/drive); ``seed``: the training seed; ``group``: the world (dataset) it
    belongs to — blocks and seeds resample within a group."""

    a: np.ndarray
    b: np.ndarray
    blocks: np.ndarray
    seed: int
    group: str = ""

    def __post_init__(self) -> None:
        a, b = np.asarray(self.a, dtype=np.float64), np.asarray(self.b, dtype=np.float64)
        blocks = np.asarray(self.blocks)
        if a.ndim != 1 or a.shape != b.shape or blocks.shape != a.shape:
            raise ValueError(f"a, b and blocks must be (N,) alike, got {a.shape}, {b.shape}, {blocks.shape}")
        if a.size == 0:
            raise ValueError("a pair needs at least one frame")
        if not (np.isfinite(a).all() and np.isfinite(b).all()):
            raise ValueError("per-frame values must be finite")
        object.__setattr__(self, "a", a)
        object.__setattr__(self, "b", b)
        object.__setattr__(self, "blocks", blocks)


@dataclass(frozen=True)
class Run:
    """One run's per-frame metric on its world's test set: ``values`` (N,), ``blocks`` (N,), ``seed``,
    ``group`` (as in ``Pair``)."""

    values: np.ndarray
    blocks: np.ndarray
    seed: int
    group: str = ""


@dataclass(frozen=True)
class Difference:
    """b − a (for error metrics positive = b worse): ``mean`` and its ``level`` interval [lo, hi];
    ``a_mean``, ``b_mean`` the two rows' means (mean = b_mean − a_mean); ``seeds`` replicates, ``frames``
    and ``blocks`` summed over the groups' test sets; ``groups``; ``seed_means`` each replicate's mean
    difference (in the order given); ``agree`` how many of them have the sign of ``mean``; ``p`` the
    bootstrap p-value of no difference; ``frames_iid`` whether a group had one block, so that its frames
    were resampled as independent."""

    mean: float
    lo: float
    hi: float
    level: float
    seeds: int
    frames: int
    blocks: int
    seed_means: tuple[float, ...]
    agree: int = 0
    p: float = 1.0
    a_mean: float = math.nan
    b_mean: float = math.nan
    groups: int = 1
    frames_iid: bool = False


def _check(n_boot: int, level: float) -> None:
    if int(n_boot) < 1:
        raise ValueError(f"n_boot must be at least 1, got {n_boot}")
    if not 0 < level < 1:
        raise ValueError(f"level must be in (0, 1), got {level}")


def _group_draws(pairs: list[Pair], n_boot: int, gen: np.random.Generator, iid: bool) -> tuple[np.ndarray, bool]:
    """(n_boot,) sums over the drawn replicates of one group of their mean difference, and whether its
    frames were resampled as independent (one block, or ``iid``)."""
    labels = sorted(set(pairs[0].blocks.tolist()), key=str)
    for p in pairs[1:]:
        if sorted(set(p.blocks.tolist()), key=str) != labels:
            raise ValueError(f"the replicates of group {p.group!r} are scored on different sequence blocks")
    frames_iid = iid or len(labels) == 1
    if frames_iid:  # every frame its own block (by position: replicates of a group share their frames)
        n = pairs[0].a.size
        if any(p.a.size != n for p in pairs):
            raise ValueError(f"the replicates of group {pairs[0].group!r} hold different numbers of frames")
        idx = [np.arange(n)] * len(pairs)
        n_blocks = n
    else:
        where = {lab: k for k, lab in enumerate(labels)}
        idx = [np.array([where[x] for x in p.blocks.tolist()]) for p in pairs]
        n_blocks = len(labels)
    # per replicate, each block's sum of differences and its frame count: (S, B)
    sums = np.stack([np.bincount(i, p.b - p.a, n_blocks) for p, i in zip(pairs, idx, strict=True)])
    counts = np.stack([np.bincount(i, None, n_blocks) for i in idx]).astype(np.float64)
    w = gen.multinomial(n_blocks, np.full(n_blocks, 1.0 / n_blocks), size=n_boot).astype(np.float64)  # (n_boot, B)
    means = (w @ sums.T) / (w @ counts.T)  # (n_boot, S): each replicate's mean under the block draw
    s = len(pairs)
    v = gen.multinomial(s, np.full(s, 1.0 / s), size=n_boot).astype(np.float64)  # (n_boot, S): seed draw
    return (v * means).sum(axis=1), frames_iid


def _snap(x, tol: float):
    """``x`` with every value within ``tol`` of zero set to 0."""
    return np.where(np.abs(x) < tol, 0.0, x)


def paired_difference(pairs: Sequence[Pair], n_boot: int = 4000, level: float = 0.95, rng: int = 0,
                      resample: str = "blocks") -> Difference:
    """The difference b − a of ``pairs`` with its hierarchical bootstrap interval (module docstring).
    ``resample``: ``"blocks"`` (sequence blocks, the default) or ``"frames"`` (every frame independent:
    what ignoring the sequences would give). Deterministic for a given ``rng``."""
    pairs = list(pairs)
    if not pairs:
        raise ValueError("no pairs to compare")
    if resample not in ("blocks", "frames"):
        raise ValueError(f"resample must be blocks or frames, got {resample!r}")
    _check(n_boot, level)
    gen = np.random.default_rng(rng)
    groups: dict[str, list[Pair]] = {}
    for p in pairs:
        groups.setdefault(p.group, []).append(p)
    total = np.zeros(int(n_boot))
    frames = blocks = 0
    iid_any = False
    for members in groups.values():
        seeds = [p.seed for p in members]
        if len(set(seeds)) != len(seeds):
            raise ValueError(f"group {members[0].group!r} repeats a seed: {seeds}")
        draws, iid = _group_draws(members, int(n_boot), gen, resample == "frames")
        total += draws
        iid_any |= iid and resample == "blocks"
        frames += max(p.a.size for p in members)
        blocks += len(set(members[0].blocks.tolist()))
    # rounding: a difference below 1e-12 of the metric's size is zero (a shift of exactly 0 sums to ±1e-17)
    tol = 1e-12 * max(1.0, max(float(np.abs(p.a).max()) + float(np.abs(p.b).max()) for p in pairs))
    boot = _snap(total / len(pairs), tol)
    seed_means = tuple(float(_snap(np.mean(p.b - p.a), tol)) for p in pairs)
    mean = float(_snap(np.mean(seed_means), tol))
    lo, hi = np.quantile(boot, [(1 - level) / 2, (1 + level) / 2])
    p_value = min(1.0, 2 * min(float(np.mean(boot <= 0)), float(np.mean(boot >= 0))))
    agree = sum(1 for m in seed_means if np.sign(m) == np.sign(mean) != 0)
    return Difference(mean, float(lo), float(hi), float(level), len(pairs), frames, blocks, seed_means,
                      agree, p_value, float(np.mean([p.a.mean() for p in pairs])),
                      float(np.mean([p.b.mean() for p in pairs])), len(groups), iid_any)


def pair_runs(a: Sequence[Run], b: Sequence[Run]) -> list[Pair]:
    """Pairs of two rows' runs matched by (group, seed); a run without its partner is left out."""
    index = {(r.group, r.seed): r for r in a}
    out = []
    for r in b:
        m = index.get((r.group, r.seed))
        if m is None:
            continue
        if not np.array_equal(np.asarray(m.blocks), np.asarray(r.blocks)):
            raise ValueError(f"seed {r.seed} of group {r.group!r}: the two runs are scored on different frames")
        out.append(Pair(m.values, r.values, r.blocks, r.seed, r.group))
    return out


def versus_constant(runs: Sequence[Run], constant: float | np.ndarray | Mapping[str, np.ndarray],
                    n_boot: int = 4000, level: float = 0.95, rng: int = 0) -> Difference:
    """The row of ``runs`` (b) against a fixed reference (a): ``constant`` is one number, an (N,)
    per-frame array for every group, or a per-frame array per group name (each world's best constant
    on its own test frames). Negative = the row is below the constant (it learned, for abs rel)."""
    pairs = []
    for r in runs:
        c = constant[r.group] if isinstance(constant, Mapping) else constant
        v = np.asarray(r.values, dtype=np.float64)
        pairs.append(Pair(np.broadcast_to(np.asarray(c, dtype=np.float64), v.shape).copy(), v, r.blocks,
                          r.seed, r.group))
    return paired_difference(pairs, n_boot, level, rng)


def verdict(d: Difference, claim: str, margin: float = 0.0) -> str:
    """``"reproduces"``, ``"not distinguishable"`` or ``"contradicts"`` for ``claim`` (``CLAIMS``) on b − a.

    ``b<a``: reproduces when hi < 0, contradicts when lo > 0. ``b>a``: the mirror. ``b<=a`` (b not worse
    by more than ``margin``): reproduces when hi < margin, contradicts when lo > margin. ``b>=a``: the
    mirror (reproduces when lo > −margin, contradicts when hi < −margin). ``margin`` ≥ 0 applies to the
    non-inferiority claims only."""
    if claim not in CLAIMS:
        raise ValueError(f"claim must be one of {', '.join(CLAIMS)}, got {claim!r}")
    if not (math.isfinite(margin) and margin >= 0):
        raise ValueError(f"margin must be a finite number >= 0, got {margin}")
    if claim in ("b<a", "b>a") and margin:
        raise ValueError(f"claim {claim} takes no margin (use b<=a or b>=a)")
    sign = 1.0 if claim in ("b<a", "b<=a") else -1.0
    lo, hi = (d.lo, d.hi) if sign > 0 else (-d.hi, -d.lo)  # now the claim reads "b − a below margin"
    if hi < margin:
        return "reproduces"
    if lo > margin:
        return "contradicts"
    return "not distinguishable"
