"""experiments/woodscape_pairs.py's reading: from the paired statistics of the per-frame abs rel; no
choice when no variant learned."""

from __future__ import annotations

import numpy as np
import pytest

from .scripts import load


@pytest.fixture(scope="module")
def W():
    return load("woodscape_pairs")


def _frames(level: float, seed: int, n: int = 24) -> dict:
    e = np.random.default_rng(seed).normal(0, 0.01, n // 2)
    return {"abs_rel": (level + np.concatenate([e, -e[::-1]])).tolist(), "constant": [0.5] * n,
            "sequence": [f"ids {k}" for k in np.repeat(np.arange(4), n // 4)]}


def test_no_variant_learned_is_inconclusive(W):
    # as in the measured pass: every variant at the best constant (there 0.496 / 0.501 / 0.486 against 0.498)
    pf = {name: {s: _frames(0.5, 10 * s + k) for s in (0, 1)}
          for k, name in enumerate((W.FULL, "no backward sequence", "forward only"))}
    lines = W.reading(pf, n_boot=500)
    assert lines[-1].startswith("- Inconclusive: no variant learned")
    assert sum("not shown to have learned" in x for x in lines) == 3
    assert not any("Choice" in x for x in lines)


def test_a_learned_variant_lower_than_everything_on_is_the_choice(W):
    pf = {W.FULL: {s: _frames(0.40, s) for s in (0, 1, 2)},
          "no backward sequence": {s: _frames(0.30, 10 + s) for s in (0, 1, 2)},
          "forward only": {s: _frames(0.52, 20 + s) for s in (0, 1, 2)}}
    lines = W.reading(pf, n_boot=500)
    assert lines[0].startswith(f"- {W.FULL} against the best constant depth") and "— learned" in lines[0]
    assert "— worse than the constant" in lines[2]
    assert any(x.startswith("- no backward sequence against backward + consistency:") and "reproduces" in x
               for x in lines)
    assert lines[-1] == ("- Choice: no backward sequence measured better; urdn's default for pairs should "
                         "follow it.")


def test_frames_take_the_per_image_rows(W):
    rows = [{"abs_rel": 0.3, "constant_abs_rel": 0.5, "sequence": "ids 1-2"}]
    assert W.frames(rows) == {"abs_rel": [0.3], "constant": [0.5], "sequence": ["ids 1-2"]}
