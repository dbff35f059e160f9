"""experiments/woodscape_pairs.py's reading: the two-frame choice follows only differences beyond the
seed spread."""

from __future__ import annotations

import importlib.util
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]


@pytest.fixture(scope="module")
def W():
    spec = importlib.util.spec_from_file_location("woodscape_pairs", ROOT / "experiments" / "woodscape_pairs.py")
    mod = importlib.util.module_from_spec(spec)
    sys.modules.setdefault("woodscape_pairs", mod)
    spec.loader.exec_module(mod)
    return mod


def test_within_spread_keeps_the_paper_components(W):
    lines = W.reading({W.FULL: [0.30, 0.34], "no backward sequence": [0.31, 0.32],
                       "forward only": [0.35, 0.37]}, constant=0.45)
    assert "Runs that beat it with every seed: backward + consistency, no backward sequence, forward only." \
        in lines[0]
    # −0.005 against a spread of 0.04: within
    assert "no backward sequence: 0.315 against 0.320 (-0.005; seed spread 0.040): within" in lines[1]
    # +0.040 against a spread of 0.04: not beyond it
    assert "forward only: 0.360 against 0.320 (+0.040; seed spread 0.040): within" in lines[2]
    assert lines[-1].startswith("- Choice: no variant beats everything on")


def test_a_variant_better_beyond_the_spread_is_the_choice(W):
    lines = W.reading({W.FULL: [0.40, 0.42], "no backward sequence": [0.30, 0.31],
                       "forward only": [0.50, 0.52]}, constant=0.41)
    assert "Runs that beat it with every seed: no backward sequence." in lines[0]
    assert "no backward sequence: 0.305 against 0.410 (-0.105; seed spread 0.020): better" in lines[1]
    assert "forward only: 0.510 against 0.410 (+0.100; seed spread 0.020): worse" in lines[2]
    assert lines[-1] == ("- Choice: no backward sequence measured better; urdn's default for pairs should "
                         "follow it.")


def test_one_seed_decides_nothing(W):
    lines = W.reading({W.FULL: [0.40], "no backward sequence": [0.20]}, constant=0.5)
    assert "one seed, no spread): within the seed spread" in lines[1]
    assert lines[-1].startswith("- Choice: no variant beats")
