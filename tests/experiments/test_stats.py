"""experiments/stats.py on synthetic inputs with known answers: identical rows, the detection rate of a
known shift against the noncentral-t power, the false-positive rate, sequence blocks against i.i.d.
resampling on correlated frames, the interval against closed forms, and every claim's verdict."""

from __future__ import annotations

import numpy as np
import pytest
from scipy import stats as sps

from .scripts import load


@pytest.fixture(scope="module")
def S():
    return load("stats")


def _iid(n: int) -> np.ndarray:
    return np.arange(n)  # every frame its own sequence


def test_identical_rows_give_exactly_zero(S):
    a = np.random.default_rng(0).uniform(0.1, 0.5, 40)
    blocks = np.repeat(np.arange(4), 10)
    d = S.paired_difference([S.Pair(a, a.copy(), blocks, seed) for seed in range(3)], n_boot=500)
    assert d.mean == d.lo == d.hi == 0.0 and d.p == 1.0
    assert (d.seeds, d.frames, d.blocks, d.groups) == (3, 40, 4, 1)
    assert d.seed_means == (0.0, 0.0, 0.0) and d.agree == 0
    assert S.verdict(d, "b<a") == "not distinguishable" and S.verdict(d, "b<=a", 0.01) == "reproduces"


def test_two_runs_of_one_row_contain_zero(S):
    # two seeds of the same row: b − a is noise around 0
    g = np.random.default_rng(1)
    blocks = np.repeat(np.arange(5), 8)
    pairs = [S.Pair(g.normal(0.3, 0.05, 40), g.normal(0.3, 0.05, 40), blocks, s) for s in range(3)]
    d = S.paired_difference(pairs, n_boot=2000)
    assert d.lo < 0 < d.hi
    assert d.mean == pytest.approx(np.mean([p.b.mean() - p.a.mean() for p in pairs]))
    assert d.mean == pytest.approx(d.b_mean - d.a_mean)


def test_deterministic_for_a_given_rng(S):
    g = np.random.default_rng(2)
    pairs = [S.Pair(g.normal(size=30), g.normal(size=30), np.repeat(np.arange(10), 3), 0)]
    one, two = S.paired_difference(pairs, rng=7), S.paired_difference(pairs, rng=7)
    assert one == two
    assert S.paired_difference(pairs, rng=8).lo != one.lo


def test_iid_normal_interval_matches_the_t_interval(S):
    n = 200
    x = np.random.default_rng(3).normal(0.02, 0.1, n)
    d = S.paired_difference([S.Pair(np.zeros(n), x, _iid(n), 0)], n_boot=8000)
    half = sps.t.ppf(0.975, n - 1) * x.std(ddof=1) / np.sqrt(n)
    assert d.mean == pytest.approx(x.mean())
    assert d.lo == pytest.approx(x.mean() - half, abs=0.06 * half)
    assert d.hi == pytest.approx(x.mean() + half, abs=0.06 * half)
    # the p-value follows the same normal approximation
    z = x.mean() / (x.std(ddof=1) / np.sqrt(n))
    assert d.p == pytest.approx(2 * sps.norm.sf(abs(z)), abs=0.01)


def _rates(S, shift: float, n: int, sims: int, seed: int) -> float:
    g = np.random.default_rng(seed)
    hits = 0
    for k in range(sims):
        x = g.normal(shift, 1.0, n)
        d = S.paired_difference([S.Pair(np.zeros(n), x, _iid(n), 0)], n_boot=500, rng=k)
        hits += d.lo > 0 or d.hi < 0
    return hits / sims


def test_false_positive_rate_is_near_five_percent(S):
    rate = _rates(S, 0.0, 30, 400, seed=4)
    # the percentile bootstrap at n = 30 is slightly liberal (~6 %); 400 sims: sd 1.1 %
    assert 0.025 <= rate <= 0.09, rate


def test_a_known_shift_is_detected_at_the_computed_power(S):
    n, shift = 30, 2.8 / np.sqrt(30)  # 2.8 σ/√n: power ≈ 0.8
    # the bootstrap interval is mean ± z·s·√((n−1)/n)/√n: it rejects when |t| > z·√((n−1)/n), t noncentral
    c = sps.norm.ppf(0.975) * np.sqrt((n - 1) / n)
    nc = shift * np.sqrt(n)
    power = sps.nct.sf(c, n - 1, nc) + sps.nct.cdf(-c, n - 1, nc)
    assert 0.75 < power < 0.85
    rate = _rates(S, shift, n, 400, seed=5)
    assert rate == pytest.approx(power, abs=0.07), (rate, power)


def test_sequence_blocks_widen_the_interval_of_correlated_frames(S):
    # 10 sequences of 20 frames, each sequence its own offset (σ between = σ within): ρ = 0.5
    g = np.random.default_rng(6)
    k, m = 10, 20
    offsets = g.normal(0, 1, k)
    x = np.repeat(offsets, m) + g.normal(0, 1, k * m)
    blocks = np.repeat(np.arange(k), m)
    pair = [S.Pair(np.zeros(k * m), x, blocks, 0)]
    by_block = S.paired_difference(pair, n_boot=8000)
    by_frame = S.paired_difference(pair, n_boot=8000, resample="frames")
    wb, wf = by_block.hi - by_block.lo, by_frame.hi - by_frame.lo
    assert wb > 2 * wf  # design effect √(1 + (m − 1)ρ) ≈ 3.2
    # closed forms: the block bootstrap of equal blocks is the bootstrap of the k block means
    z = sps.norm.ppf(0.975)
    means = x.reshape(k, m).mean(axis=1)
    assert wb == pytest.approx(2 * z * means.std(ddof=0) / np.sqrt(k), rel=0.12)
    assert wf == pytest.approx(2 * z * x.std(ddof=0) / np.sqrt(k * m), rel=0.08)
    assert not by_block.frames_iid and not by_frame.frames_iid


def test_ar1_frames_blocks_wider_than_iid(S):
    # AR(1) within each sequence (φ = 0.9): neighbouring frames of a drive look alike
    g = np.random.default_rng(7)
    k, m, phi = 8, 25, 0.9
    e = g.normal(0, 1, (k, m))
    x = np.zeros((k, m))
    x[:, 0] = e[:, 0] / np.sqrt(1 - phi**2)
    for t in range(1, m):
        x[:, t] = phi * x[:, t - 1] + e[:, t]
    pair = [S.Pair(np.zeros(k * m), x.ravel(), np.repeat(np.arange(k), m), 0)]
    wb = np.subtract(*[getattr(S.paired_difference(pair, n_boot=4000), f) for f in ("hi", "lo")])
    wf = np.subtract(*[getattr(S.paired_difference(pair, n_boot=4000, resample="frames"), f) for f in ("hi", "lo")])
    assert wb > 2 * wf


def test_seed_stage_by_hand(S):
    # every frame of seed 0 differs by 1, of seed 1 by 3: the block stage adds nothing, and the seed
    # stage draws {1, 1}, {1, 3}, {3, 3} with probabilities 1/4, 1/2, 1/4: mean 1, 2, 3
    blocks = np.repeat(np.arange(3), 4)
    pairs = [S.Pair(np.zeros(12), np.full(12, v), blocks, s) for s, v in ((0, 1.0), (1, 3.0))]
    d = S.paired_difference(pairs, n_boot=4000)
    assert (d.mean, d.lo, d.hi) == (2.0, 1.0, 3.0)
    assert d.seed_means == (1.0, 3.0) and d.agree == 2 and d.p == 0.0
    assert S.verdict(d, "b>a") == "reproduces" and S.verdict(d, "b<a") == "contradicts"


def test_groups_resample_apart(S):
    # world A: two seeds at +1; world B: one seed at −1. Seeds never cross worlds and each world's
    # replicates are fixed: every draw is (1 + 1 − 1) / 3
    bl = np.repeat(np.arange(2), 3)
    pairs = [S.Pair(np.zeros(6), np.ones(6), bl, 0, "A"), S.Pair(np.zeros(6), np.ones(6), bl, 1, "A"),
             S.Pair(np.zeros(6), -np.ones(6), bl, 0, "B")]
    d = S.paired_difference(pairs, n_boot=1000)
    assert d.lo == pytest.approx(1 / 3) and d.hi == pytest.approx(1 / 3) and d.mean == pytest.approx(1 / 3)
    assert (d.groups, d.seeds, d.frames, d.blocks, d.agree) == (2, 3, 12, 4, 2)


def test_one_block_falls_back_to_frames_and_says_so(S):
    x = np.random.default_rng(8).normal(0.1, 1, 50)
    d = S.paired_difference([S.Pair(np.zeros(50), x, np.zeros(50, int), 0)], n_boot=2000)
    assert d.frames_iid and d.lo < d.hi
    assert (d.lo, d.hi) == (lambda e: (e.lo, e.hi))(
        S.paired_difference([S.Pair(np.zeros(50), x, np.zeros(50, int), 0)], n_boot=2000, resample="frames"))


def test_versus_constant(S):
    blocks = np.repeat(np.arange(4), 5)
    const = np.linspace(0.4, 0.6, 20)
    runs = [S.Run(const - 0.1 + 0.01 * s, blocks, s) for s in range(3)]
    d = S.versus_constant(runs, const, n_boot=1000)
    assert d.mean == pytest.approx(-0.09) and d.hi < 0 and S.verdict(d, "b<a") == "reproduces"
    # a per-group constant and a scalar one
    d2 = S.versus_constant([S.Run(np.full(20, 0.5), blocks, 0, "w")], {"w": np.full(20, 0.5)})
    assert d2.mean == d2.lo == d2.hi == 0.0
    d3 = S.versus_constant([S.Run(np.full(20, 0.6), blocks, 0)], 0.5)
    assert d3.mean == pytest.approx(0.1) and S.verdict(d3, "b<a") == "contradicts"


def test_pair_runs_matches_group_and_seed(S):
    bl = np.arange(3)
    a = [S.Run(np.zeros(3), bl, 0, "k"), S.Run(np.zeros(3), bl, 1, "k")]
    b = [S.Run(np.ones(3), bl, 1, "k"), S.Run(np.ones(3), bl, 2, "k")]
    pairs = S.pair_runs(a, b)
    assert [(p.seed, p.group) for p in pairs] == [(1, "k")]
    with pytest.raises(ValueError, match="different frames"):
        S.pair_runs(a, [S.Run(np.ones(3), np.array([0, 0, 1]), 0, "k")])


def _d(S, lo: float, hi: float):
    return S.Difference((lo + hi) / 2, lo, hi, 0.95, 3, 30, 3, (0.0,) * 3)


@pytest.mark.parametrize("lo,hi,claim,margin,want", [
    (-0.05, -0.01, "b<a", 0.0, "reproduces"),
    (-0.05, 0.01, "b<a", 0.0, "not distinguishable"),
    (0.01, 0.05, "b<a", 0.0, "contradicts"),
    (0.01, 0.05, "b>a", 0.0, "reproduces"),
    (-0.01, 0.05, "b>a", 0.0, "not distinguishable"),
    (-0.05, -0.01, "b>a", 0.0, "contradicts"),
    (-0.05, 0.005, "b<=a", 0.01, "reproduces"),      # b at most 0.005 worse: within the margin
    (-0.05, 0.02, "b<=a", 0.01, "not distinguishable"),
    (0.015, 0.05, "b<=a", 0.01, "contradicts"),      # b worse by more than the margin for sure
    (-0.005, 0.05, "b>=a", 0.01, "reproduces"),
    (-0.05, -0.015, "b>=a", 0.01, "contradicts"),
])
def test_verdicts(S, lo, hi, claim, margin, want):
    assert S.verdict(_d(S, lo, hi), claim, margin) == want


def test_bad_arguments(S):
    with pytest.raises(ValueError, match="claim must be"):
        S.verdict(_d(S, 0, 1), "b=a")
    with pytest.raises(ValueError, match="margin"):
        S.verdict(_d(S, 0, 1), "b<=a", -0.1)
    with pytest.raises(ValueError, match="takes no margin"):
        S.verdict(_d(S, 0, 1), "b<a", 0.1)
    with pytest.raises(ValueError, match="no pairs"):
        S.paired_difference([])
    with pytest.raises(ValueError, match="alike"):
        S.Pair(np.zeros(3), np.zeros(4), np.zeros(3), 0)
    with pytest.raises(ValueError, match="finite"):
        S.Pair(np.array([0.0, np.nan]), np.zeros(2), np.zeros(2), 0)
    p = S.Pair(np.zeros(3), np.ones(3), np.arange(3), 0)
    with pytest.raises(ValueError, match="repeats a seed"):
        S.paired_difference([p, p])
    with pytest.raises(ValueError, match="level"):
        S.paired_difference([p], level=1.0)
    with pytest.raises(ValueError, match="different sequence blocks"):
        S.paired_difference([p, S.Pair(np.zeros(3), np.ones(3), np.array([0, 0, 1]), 1)])


def _coverage(S, sa: float, sb: float, sims: int = 100, n: int = 8, m: int = 8) -> np.ndarray:
    """Share of simulated datasets whose interval holds the true difference 0, for (hierarchical, frames
    i.i.d., seeds averaged into one replicate): n seeds with an offset each (σ sa), n test sequences with an
    offset each shared by the seeds (σ sb: the same test frames), m frames a sequence with unit noise."""
    g = np.random.default_rng(9)
    blocks = np.repeat(np.arange(n), m)
    hit = np.zeros(3)
    for i in range(sims):
        d = g.normal(0, sa, (n, 1)) + np.repeat(g.normal(0, sb, n), m) + g.normal(0, 1, (n, n * m))
        pairs = [S.Pair(np.zeros(n * m), d[s], blocks, s) for s in range(n)]
        got = (S.paired_difference(pairs, n_boot=300, rng=i),
               S.paired_difference(pairs, n_boot=300, rng=i, resample="frames"),
               S.paired_difference([S.Pair(np.zeros(n * m), d.mean(axis=0), blocks, 0)], n_boot=300, rng=i))
        hit += [x.lo <= 0 <= x.hi for x in got]
    return hit / sims


@pytest.mark.slow  # 600 intervals (~1.5 s)
def test_both_stages_are_needed_for_coverage(S):
    # sequences dominate: ignoring them (frames i.i.d.; expected coverage P(|Z| < 1.96·0.42) ≈ 0.6) loses it;
    # seeds dominate: ignoring them (≈ 0.3) loses it. The hierarchical interval covers in both, short of 95 %
    # with 8 sequences and 8 seeds (the percentile bootstrap of few units is narrow: the report says so)
    blocks_first, seeds_first = _coverage(S, sa=0.2, sb=1.5), _coverage(S, sa=1.5, sb=0.2)
    assert blocks_first[0] >= 0.8 and seeds_first[0] >= 0.8, (blocks_first, seeds_first)
    assert blocks_first[1] <= 0.72 and seeds_first[2] <= 0.45, (blocks_first, seeds_first)
