"""Reading seed-to-seed differences: a claim counts as reproduced only when its difference exceeds the
seed spread. Pure functions of abs rel lists (one value per seed); ``experiments/reproduce.py`` writes
their sentences into docs/results.md."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


def spread(values: list[float]) -> float | None:
    """max − min over the seeds; None with fewer than two seeds."""
    return float(max(values) - min(values)) if len(values) > 1 else None


@dataclass(frozen=True)
class Difference:
    """``other`` against ``base``: ``diff`` = mean(other) − mean(base); ``spread`` = the larger of
    the two rows' seed spreads (None when either row has one seed); ``exceeds`` whether |diff| is
    beyond it (False when there is no spread)."""

    base: float
    other: float
    diff: float
    spread: float | None
    exceeds: bool


def difference(base: list[float], other: list[float]) -> Difference:
    """Compare two rows' per-seed values (abs rel, lower is better)."""
    if not base or not other:
        raise ValueError("each row needs at least one seed's value")
    sa, sb = spread(base), spread(other)
    s = None if sa is None or sb is None else max(sa, sb)
    d = float(np.mean(other) - np.mean(base))
    return Difference(float(np.mean(base)), float(np.mean(other)), d, s, s is not None and abs(d) > s)


def worse_claim(d: Difference, paper: str) -> tuple[str, bool]:
    """The verdict on a claim that ``other`` is worse than ``base`` (e.g. an ablation removes a term
    that helps). Returns (sentence, reproduced)."""
    head = f"{d.other:.3f} against {d.base:.3f} ({d.diff:+.3f}"
    if d.spread is None:
        return head + "; one seed, no spread) — not reproduced: one seed cannot separate this from run-to-run " \
                      f"noise. Paper: {paper}.", False
    tail = f"; seed spread {d.spread:.3f})"
    if not d.exceeds:
        return head + tail + f" — within the seed spread: not reproduced (no measurable effect). Paper: {paper}.", False
    if d.diff > 0:
        return head + tail + f" — worse beyond the seed spread: reproduced. Paper: {paper}.", True
    return head + tail + f" — better beyond the seed spread: the opposite of the paper. Paper: {paper}.", False


def match_claim(d: Difference, paper: str, who: str = "Paper") -> tuple[str, bool | None]:
    """The verdict on a claim that ``other`` (raw) is at least as good as ``base`` (rectified).
    Returns (sentence, reproduced): True when ``other`` is better beyond the spread, None when the
    difference is within the spread (consistent with the claim, not a measured difference), False when
    ``other`` is worse beyond it or there is one seed. ``who`` names whose claim it is."""
    head = f"{d.other:.3f} against {d.base:.3f} ({d.diff:+.3f}"
    if d.spread is None:
        return head + f"; one seed, no spread) — undecided with one seed. {who}: {paper}.", False
    tail = f"; seed spread {d.spread:.3f})"
    if not d.exceeds:
        return head + tail + " — within the seed spread: the two are not distinguishable here, which is " \
                             f"consistent with the {'paper' if who == 'Paper' else 'claim'} but no measured " \
                             f"difference. {who}: {paper}.", None
    if d.diff < 0:
        return head + tail + f" — better beyond the seed spread. {who}: {paper}.", True
    return head + tail + f" — worse beyond the seed spread: not reproduced. {who}: {paper}.", False


def beats_constant(learned: list[float], constant: list[float], margin: float = 0.8,
                   seeds: list | None = None) -> str:
    """How validation abs rel compares with the best constant's, seed by seed (``margin``: the share of the
    constant's abs rel a learned model must stay below to count as clearly beating it; ``seeds``: the
    seeds' names, for the seed-by-seed verdict when they disagree)."""
    pairs = list(zip(learned, constant, strict=True))
    if not pairs:
        return "no validation"
    ratios = [a / c for a, c in pairs]
    each = ", ".join(f"{a:.3f} against {c:.3f} ({r:.1f}×)" for (a, c), r in zip(pairs, ratios, strict=True))
    if all(r < margin for r in ratios):
        return f"{each}: every seed beats the constant clearly"
    if all(r > 1 for r in ratios):
        worst = max(ratios)
        return f"{each}: every seed is worse than the constant (up to {worst:.1f}× its abs rel)"
    names = [str(x) for x in seeds] if seeds is not None else [str(i) for i in range(len(ratios))]
    verdicts = []
    for name, r in zip(names, ratios, strict=True):
        if r >= 1:
            verdicts.append(f"seed {name} is worse than the constant ({r:.2f}× its abs rel: it has not learned)")
        elif r >= margin:
            verdicts.append(f"seed {name} is below it by {1 - r:.0%}, short of the {1 - margin:.0%} that counts as "
                            "clearly beating it")
        else:
            verdicts.append(f"seed {name} beats it clearly (by {1 - r:.0%})")
    return f"{each}: not every seed beats the constant clearly — " + "; ".join(verdicts)
