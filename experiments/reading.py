"""The readings of docs/results.md (and docs/woodscape_pairs.md): sentences rendered from a
``stats.Difference`` (b − a of two rows' per-frame metrics, with its hierarchical bootstrap interval:
``experiments/stats.py``) and its verdict on a claim. Pure functions of Differences; nothing here
computes a statistic.

A claim "reproduces" only when its interval excludes zero (or the margin) in the claimed direction,
"contradicts" when it excludes it the other way, and is "not distinguishable" otherwise.
"""

from __future__ import annotations

import sys
from collections.abc import Mapping, Sequence
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
import stats as S  # noqa: E402

PAPER_TABLE1 = "training on raw distorted frames matches training on rectified ones (Table 1)"
PAPER_TABLE2 = "each term removed makes abs rel worse (Table 2, cumulative)"


def describe(d: S.Difference, unit: str = "") -> str:
    """``+0.012 (95 % interval −0.004 to +0.028, p = 0.14; 2 of 3 seeds agree in sign; 84 test frames in 3
    sequences)`` and, where they apply, the interval's limits (one seed; frames resampled as independent)."""
    u = f" {unit}" if unit else ""
    if all(m == 0 for m in d.seed_means):
        sign = "the two rows identical on every frame" if d.lo == d.hi == 0 else "every seed's mean 0"
    else:
        sign = f"{d.agree} of {d.seeds} seed{'s' if d.seeds != 1 else ''} agree{'s' if d.seeds == 1 else ''} in sign"
    worlds = f", {d.groups} worlds" if d.groups > 1 else ""
    notes = []
    if d.seeds == 1:
        notes.append("one seed: the interval holds no seed-to-seed variance")
    if d.frames_iid:
        notes.append("one test sequence: its frames resampled as if independent, so the interval is too narrow "
                     "for frames of one drive")
    return (f"{_f(d.mean)}{u} ({100 * d.level:g} % interval {_f(d.lo)} to {_f(d.hi)}, p {_p(d.p)}; {sign}; "
            f"{d.frames} test frames in {d.blocks} sequence{'s' if d.blocks != 1 else ''}{worlds}"
            + "".join(f"; {n}" for n in notes) + ")")


def _f(x: float) -> str:
    """``+0.012``: three decimals with a sign, never ``-0.000``."""
    return f"{round(x, 3) + 0.0:+.3f}"


def _p(p: float) -> str:
    return "< 0.001" if p < 0.001 else f"= {p:.3f}"


def claim(d: S.Difference, kind: str, paper: str, margin: float = 0.0, who: str = "Paper") -> tuple[str, str]:
    """(sentence, verdict) of a claim on b − a (``stats.verdict``): the difference, what the interval says,
    and whose claim it is."""
    v = S.verdict(d, kind, margin)
    m = f" by more than {margin:.3f}" if margin else ""
    if kind in ("b<a", "b>a"):
        side = "below" if kind == "b<a" else "above"
        why = {"reproduces": f"the interval lies {side} zero: {v}",
               "contradicts": f"the interval lies on the other side of zero: {v} the claim",
               "not distinguishable": "the interval contains zero: not distinguishable (no measured difference)"}[v]
    else:
        edge = f"+{margin:.3f}" if kind == "b<=a" else f"-{margin:.3f}"
        word = "worse" if kind == "b<=a" else "lower"
        why = {"reproduces": f"the interval stays within the margin {edge}: {v} (not {word}{m})",
               "contradicts": f"the interval lies wholly beyond the margin {edge}: {v} the claim ({word}{m})",
               "not distinguishable": f"the interval reaches beyond the margin {edge}: not distinguishable "
                                      f"(being {word}{m} is not ruled out)"}[v]
    return f"{describe(d)} — {why}. {who}: {paper}.", v


def table1(d: S.Difference, view: str, margin: float, not_like_for_like: Sequence[str] = ()) -> list[str]:
    """Table 1's reading for one view: ``d`` = raw − rectified abs rel (a = rectified, b = raw). The claim
    read is "raw is not worse than rectified" (non-inferiority, ``margin`` abs rel) against the paper's
    "matches"; an interval wholly below zero is said to be more than the paper claims, not counted as
    support. ``not_like_for_like``: what differs between the two beyond the camera (``like_for_like``)."""
    text, v = claim(d, "b<=a", PAPER_TABLE1, margin)
    head = {"reproduces": "raw is not worse than rectified",
            "not distinguishable": "not shown that raw is not worse than rectified",
            "contradicts": "raw is worse than rectified"}[v]
    out = [f"- Table 1, {view} view, raw − rectified abs rel: {head} (margin {margin:.3f}): {text}"]
    if S.verdict(d, "b<a") == "reproduces":
        out.append("  - Raw is also lower outright (the interval excludes zero below it): the paper claims a match, "
                   "not a gain, and with what is not like for like below this is no evidence that raw frames "
                   "train better.")
    if not_like_for_like:
        out.append("  - Not like for like: " + "; ".join(not_like_for_like) + ".")
    return out


def like_for_like(points: Mapping[str, int] | None = None, resize: Mapping[str, tuple[float, float]] | None = None,
                  steps: int | None = None, train_frames: int | None = None) -> list[str]:
    """What the Table 1 comparison does not hold equal: the field of view (``points``: LiDAR points each
    camera's own view scores, by camera), the resize factors (x, y) from each camera's frames to the
    training size, and the budget (``steps``, ``train_frames``: a gap may be learning speed, not the
    converged claim)."""
    out = []
    if points and points.get("raw") and points.get("rectified"):
        r, c = points["raw"], points["rectified"]
        out.append(f"the raw view holds {r / c - 1:+.0%} field of view ({r:,} against {c:,} LiDAR points)")
    if resize and "raw" in resize and "rectified" in resize:
        (ax, ay), (bx, by) = resize["raw"], resize["rectified"]
        out.append(f"the frames are resized by different factors (raw ×{ax:.2f}/×{ay:.2f}, rectified "
                   f"×{bx:.2f}/×{by:.2f})")
    if steps:
        frames = f" on {train_frames} training frames" if train_frames else ""
        out.append(f"{steps} steps{frames}: a gap may be learning speed, not the converged claim")
    return out


def ablation(d: S.Difference, label: str, base: str, paper: str = PAPER_TABLE2) -> tuple[str, str]:
    """A row that removes a term (b) against the row it is compared with (a): the paper's claim is that
    it is worse, ``b>a``."""
    text, v = claim(d, "b>a", paper)
    return f"- {label} against {base}, abs rel difference: {text}", v


def learned(d: S.Difference) -> str:
    """"learned" (the row's interval against the best constant lies below zero), "worse than the
    constant" (above it) or "not shown to have learned" (``d`` = row − constant abs rel)."""
    return {"reproduces": "learned", "contradicts": "worse than the constant",
            "not distinguishable": "not shown to have learned"}[S.verdict(d, "b<a")]


def against_constant(d: S.Difference, name: str) -> str:
    """One row against the best constant depth on the same frames: ``d`` = row − constant abs rel."""
    return (f"- {name} against the best constant depth, abs rel difference: {describe(d)} — {learned(d)} "
            f"(the constant {d.a_mean:.3f}, the row {d.b_mean:.3f}).")


def woodscape(constant: Mapping[str, S.Difference], versus_full: Mapping[str, S.Difference], full: str) -> list[str]:
    """WoodScape pairs: each variant against the best constant (``constant``: variant → variant − constant)
    and every other variant against everything on (``versus_full``: variant → variant − ``full``). With
    no variant learned the comparison is inconclusive and no choice is read from it."""
    lines = [against_constant(d, name) for name, d in constant.items()]
    won = [n for n, d in constant.items() if learned(d) == "learned"]
    if not won:
        lines.append("- Inconclusive: no variant learned (no variant's interval against the best constant excludes "
                     "zero below it), so the differences between them say nothing about the components; urdn keeps "
                     "the paper's components on for pairs.")
        return lines
    better = []
    for name, d in versus_full.items():
        text, v = claim(d, "b<a", f"{name} trains better than {full}", who="Question")
        lines.append(f"- {name} against {full}: {text}")
        if v == "reproduces" and name in won:
            better.append(name)
    if full not in won:
        lines.append(f"- {full} itself is not shown to have learned: the comparisons with it are read with that.")
    lines.append(f"- Choice: {better[0]} measured better; urdn's default for pairs should follow it." if better else
                 f"- Choice: no variant is lower than {full} with an interval that excludes zero, so urdn keeps the "
                 "paper's components on for pairs (backward sequence = t reconstructing t−1, consistency between "
                 "t and t−1).")
    return lines


def deployment(focal: float, raw: S.Difference, rectified: S.Difference, gap: S.Difference) -> str:
    """The change from nominal at a focal error ``focal``: ``raw`` and ``rectified`` = each pipeline's abs rel
    at that focal minus its own at nominal (the same frames), ``gap`` = the rectified change minus the
    raw one (positive = rectifying by the nominal calibration is the more sensitive)."""
    v = S.verdict(gap, "b<a")
    which = {"reproduces": "the raw model's change is the larger",
             "contradicts": "the rectify-by-nominal pipeline's change is the larger",
             "not distinguishable": "the two changes are not distinguishable"}[v]
    return (f"- Focal {focal:+.0%}: raw changes by {describe(raw)}; rectify-by-nominal by {describe(rectified)}; "
            f"rectified's change − raw's: {_f(gap.mean)} ({100 * gap.level:g} % interval {_f(gap.lo)} to "
            f"{_f(gap.hi)}) — {which}.")
