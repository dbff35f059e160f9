"""Docstrings read like the anchors: short sentences, few asides in parentheses.

The anchors are kornia's ``geometry/camera`` and hloc. ``tests/docstring_stats.py`` measures them at
9.7 and 12.2 words per sentence, and 2.7 and 4.7 parentheses per 100 words. The packages below were
rewritten towards them. Each must stay within ``WORDS`` and ``PARENTHESES``, so it cannot drift back.
"""

from __future__ import annotations

from pathlib import Path

import pytest

import urdn_cli
from tests.docstring_stats import Stats, measure, measure_path, sentences

PACKAGE = Path(urdn_cli.__file__).parent
WORDS = 14.0
PARENTHESES = 4.5

#: a rewritten package -> its files, relative to urdn_cli/
REWRITTEN = {
    "cameras": ["cameras"],
    "calib": ["calib"],
    "lut": ["lut"],
    "data/layouts": ["data/layouts"],
    "data/synthetic": [f"data/synthetic/{m}.py" for m in (
        "__init__", "kernels", "lidar", "manifest", "odometry", "parallel", "presets", "raycast", "render",
        "texture", "trajectory", "world", "writer")],  # lens_zoo.py is another engineer's
    "evaluate/metrics.py": ["evaluate/metrics.py"],
    "evaluate/odometry.py": ["evaluate/odometry.py"],
    "evaluate/kitti_protocol.py": ["evaluate/kitti_protocol.py"],
}


def _stats(files: list[str]) -> Stats:
    return sum((measure_path(PACKAGE / f) for f in files), Stats())


@pytest.mark.parametrize("package", sorted(REWRITTEN))
def test_a_rewritten_package_keeps_its_docstrings_short(package):
    """Mean words per sentence and parentheses per 100 words of the package's docstrings."""
    s = _stats(REWRITTEN[package])
    assert s.sentences > 0
    assert s.words_per_sentence <= WORDS, f"{package}: {s.words_per_sentence:.1f} words per sentence"
    assert s.parentheses_per_100_words <= PARENTHESES, f"{package}: {s.parentheses_per_100_words:.1f} ( per 100 words"


def test_the_measure_counts_prose_only():
    """Sentences of 3, 6 and 3 words, two asides. A code span is one word and its parentheses do not
    count. A literal block and a doctest line are not prose. A list item is a sentence of its own."""
    doc = ("Depth in metres. The ``(H, W)`` map (float32) holds it::\n\n    x = f(a, b)\n\n"
           ">>> f(1)\n- one item (here)")
    assert sentences(doc) == ["Depth in metres.", "The CODE map (float32) holds it:", "- one item (here)"]
    s = measure(doc)
    assert (s.docstrings, s.sentences, s.words, s.parentheses) == (1, 3, 12, 2)
    assert s.words_per_sentence == pytest.approx(4.0) and s.parentheses_per_100_words == pytest.approx(200 / 12)


def test_sentences_end_before_a_capital_not_after_an_abbreviation():
    """``e.g. x`` does not end a sentence; ``. The`` and a blank line do."""
    assert sentences("A ray, e.g. the axis. The pixel grid.\n\nNext one") == [
        "A ray, e.g. the axis.", "The pixel grid.", "Next one"]


def test_the_synthetic_list_names_every_module_but_the_lens_zoo():
    """A new module of ``data/synthetic/`` joins the bound: the list is every module there but ``lens_zoo``."""
    have = {f"data/synthetic/{p.name}" for p in (PACKAGE / "data" / "synthetic").glob("*.py")}
    assert set(REWRITTEN["data/synthetic"]) == have - {"data/synthetic/lens_zoo.py"}
