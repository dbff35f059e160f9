"""experiments/reading.py: each rendered reading, for hand-made ``stats.Difference`` inputs (the verdicts
come from stats.verdict; the sentences say the mean, the interval, the seeds agreeing, frames, blocks)."""

from __future__ import annotations

import pytest

from .scripts import load


@pytest.fixture(scope="module")
def R():
    return load("reading")


def D(R, mean, lo, hi, seed_means=(0.01, 0.02, -0.01), **kw):
    return R.S.Difference(mean, lo, hi, 0.95, len(seed_means), 84, 3, tuple(seed_means), **kw)


def test_describe(R):
    d = D(R, -0.069, -0.09, -0.05, (-0.06, -0.08, -0.07), agree=3, p=0.0004)
    assert R.describe(d) == ("-0.069 (95 % interval -0.090 to -0.050, p < 0.001; 3 of 3 seeds agree in sign; "
                             "84 test frames in 3 sequences)")
    one = R.S.Difference(0.0, 0.0, 0.0, 0.95, 1, 28, 1, (0.0,), frames_iid=True, groups=1)
    assert R.describe(one) == ("+0.000 (95 % interval +0.000 to +0.000, p = 1.000; the two rows identical on every "
                               "frame; 28 test frames in 1 sequence; one seed: the interval holds no seed-to-seed "
                               "variance; one test sequence: its frames resampled as if independent, so the interval "
                               "is too narrow for frames of one drive)")
    two = R.S.Difference(0.01, -0.01, 0.03, 0.95, 4, 112, 6, (0.01, 0.02, 0.0, -0.01), agree=2, p=0.31, groups=2)
    assert "2 of 4 seeds agree in sign; 112 test frames in 6 sequences, 2 worlds)" in R.describe(two)


def test_table1_reads_not_worse_against_the_papers_matches(R):
    nl = R.like_for_like({"raw": 117943, "rectified": 103931}, {"raw": (0.58, 0.50), "rectified": (0.65, 0.68)},
                         500, 84)
    assert nl == ["the raw view holds +13% field of view (117,943 against 103,931 LiDAR points)",
                  "the frames are resized by different factors (raw ×0.58/×0.50, rectified ×0.65/×0.68)",
                  "500 steps on 84 training frames: a gap may be learning speed, not the converged claim"]
    # raw lower outright: non-inferiority reproduces, and the gain is not counted as the paper's claim
    lines = R.table1(D(R, -0.069, -0.09, -0.05, agree=3, p=0.0), "own", 0.01, nl)
    assert lines[0].startswith("- Table 1, own view, raw − rectified abs rel: raw is not worse than rectified "
                               "(margin 0.010): -0.069 (95 % interval -0.090 to -0.050")
    assert "the interval stays within the margin +0.010: reproduces (not worse by more than 0.010). Paper: " \
           "training on raw distorted frames matches" in lines[0]
    assert lines[1].startswith("  - Raw is also lower outright") and "no evidence that raw frames train better" \
        in lines[1]
    assert lines[2] == "  - Not like for like: " + "; ".join(nl) + "."
    # the interval reaches above the margin: not shown
    lines = R.table1(D(R, 0.004, -0.01, 0.02, p=0.5, agree=2), "shared", 0.01)
    assert len(lines) == 1 and "not shown that raw is not worse than rectified (margin 0.010)" in lines[0]
    assert "reaches beyond the margin +0.010: not distinguishable (being worse by more than 0.010 is not ruled " \
           "out)" in lines[0]
    # wholly above the margin: contradicts
    lines = R.table1(D(R, 0.05, 0.02, 0.08, agree=3), "own", 0.01)
    assert "raw is worse than rectified (margin 0.010)" in lines[0]
    assert "lies wholly beyond the margin +0.010: contradicts the claim (worse by more than 0.010)" in lines[0]


@pytest.mark.parametrize("lo,hi,want", [(0.005, 0.04, "the interval lies above zero: reproduces"),
                                        (-0.01, 0.04, "the interval contains zero: not distinguishable"),
                                        (-0.04, -0.01, "on the other side of zero: contradicts the claim")])
def test_ablation(R, lo, hi, want):
    text, v = R.ablation(D(R, (lo + hi) / 2, lo, hi), "−BS", "full")
    assert text.startswith("- −BS against full, abs rel difference: ")
    assert want in text and text.endswith("Paper: each term removed makes abs rel worse (Table 2, cumulative).")
    assert v == want.split(": ")[-1].replace(" the claim", "")


def test_learning_against_the_constant(R):
    d = D(R, -0.2, -0.25, -0.15, agree=3, p=0.0, a_mean=0.5, b_mean=0.3)
    assert R.against_constant(d, "raw") == (
        "- raw against the best constant depth, abs rel difference: -0.200 (95 % interval -0.250 to -0.150, p < "
        "0.001; 3 of 3 seeds agree in sign; 84 test frames in 3 sequences) — learned (the constant 0.500, the row "
        "0.300).")
    assert R.learned(D(R, 0.0, -0.01, 0.01)) == "not shown to have learned"
    assert R.learned(D(R, 0.3, 0.2, 0.4)) == "worse than the constant"


def test_woodscape_with_no_variant_learned_is_inconclusive(R):
    const = {"everything on": D(R, -0.002, -0.02, 0.015, a_mean=0.498, b_mean=0.496),
             "no backward sequence": D(R, 0.003, -0.01, 0.02, a_mean=0.498, b_mean=0.501),
             "forward only": D(R, -0.012, -0.03, 0.004, a_mean=0.498, b_mean=0.486)}
    lines = R.woodscape(const, {"no backward sequence": D(R, 0.005, -0.01, 0.02),
                                "forward only": D(R, -0.01, -0.02, -0.001)}, "everything on")
    assert len(lines) == 4 and all("not shown to have learned" in x for x in lines[:3])
    assert lines[3].startswith("- Inconclusive: no variant learned")
    assert not any("Choice" in x for x in lines)  # "forward only" lower than everything on is read as nothing


def test_woodscape_choice_needs_a_learned_variant_lower_than_everything_on(R):
    const = {"everything on": D(R, -0.1, -0.15, -0.05), "forward only": D(R, -0.2, -0.25, -0.15)}
    lines = R.woodscape(const, {"forward only": D(R, -0.1, -0.14, -0.06)}, "everything on")
    assert "- forward only against everything on:" in lines[2] and "the interval lies below zero: reproduces" \
        in lines[2]
    assert lines[-1] == "- Choice: forward only measured better; urdn's default for pairs should follow it."
    lines = R.woodscape(const, {"forward only": D(R, -0.01, -0.04, 0.02)}, "everything on")
    assert lines[-1].startswith("- Choice: no variant is lower than everything on with an interval that excludes "
                                "zero")


def test_deployment_reads_the_change_from_nominal(R):
    raw = D(R, 0.030, 0.02, 0.04, agree=3, p=0.0)
    rect = D(R, 0.034, 0.02, 0.05, agree=3, p=0.0)
    s = R.deployment(-0.05, raw, rect, D(R, 0.004, -0.005, 0.013))
    assert s.startswith("- Focal -5%: raw changes by +0.030 (95 % interval +0.020 to +0.040, p < 0.001;")
    assert "rectify-by-nominal by +0.034 (95 % interval +0.020 to +0.050" in s
    assert s.endswith("rectified's change − raw's: +0.004 (95 % interval -0.005 to +0.013) — the two changes are "
                      "not distinguishable.")
    s = R.deployment(0.02, raw, rect, D(R, 0.02, 0.01, 0.03))
    assert s.endswith("— the rectify-by-nominal pipeline's change is the larger.")
