"""``data.sampler = camera``: each calibration equally likely per draw, seeded, the same epoch on every
rank (each taking its share), and the uniform permutation left exactly as it was."""

from __future__ import annotations

import math
from collections import Counter

import pytest
import torch

from urdn_cli.errors import UserError
from urdn_cli.train.camera_sampler import camera_weights, draw_weights, resolve_sampler, sample_calibrations
from urdn_cli.train.loader import EpochBatches

CALIBS = [0] * 900 + [1] * 90 + [2] * 10  # three cameras, 90 % / 9 % / 1 % of the split


class _Split(torch.utils.data.Dataset):
    def __init__(self, calibs):
        self.calibs = calibs

    def __len__(self):
        return len(self.calibs)

    def sample_calibrations(self):
        return list(self.calibs)


def _drawn(order):
    return Counter(CALIBS[i] for i in order)


def test_weights_give_each_calibration_one_kth():
    w = camera_weights(CALIBS)
    assert float(w.sum()) == pytest.approx(1.0, abs=1e-12)
    for k in range(3):
        assert float(w[[i for i, c in enumerate(CALIBS) if c == k]].sum()) == pytest.approx(1 / 3, abs=1e-12)


def test_camera_draws_balance_the_cameras_within_a_binomial_tolerance_and_are_seeded():
    n = len(CALIBS)
    b = EpochBatches(n, 10, seed=7, weights=camera_weights(CALIBS))
    counts = Counter()
    for epoch in range(5):
        counts += _drawn(b.order(epoch))
    draws = 5 * n
    sd = math.sqrt(draws * (1 / 3) * (2 / 3))
    for k in range(3):  # each camera 1/3 of the draws (the uniform order gives 90 %, 9 %, 1 %)
        assert abs(counts[k] - draws / 3) < 4 * sd, counts
    assert b.order(0) == EpochBatches(n, 10, seed=7, weights=camera_weights(CALIBS)).order(0)
    assert b.order(0) != b.order(1)
    assert b.order(0) != EpochBatches(n, 10, seed=8, weights=camera_weights(CALIBS)).order(0)
    # the smallest camera's ten samples are each drawn about a third of n / 10 times per epoch
    small = Counter(i for i in b.order(0) if CALIBS[i] == 2)
    assert set(small) == set(range(990, 1000))


def test_every_rank_takes_its_share_of_one_weighted_epoch():
    n, w = len(CALIBS), camera_weights(CALIBS)
    whole = EpochBatches(n, 1, seed=3, weights=w).order(2)
    ranks = [EpochBatches(n, 1, seed=3, rank=r, world_size=2, weights=w).order(2) for r in range(2)]
    assert ranks[0] == whole[0::2] and ranks[1] == whole[1::2]


def test_the_uniform_order_is_the_permutation_it_always_was():
    g = torch.Generator()
    g.manual_seed(5 + 1)
    assert EpochBatches(50, 4, seed=5).order(1) == torch.randperm(50, generator=g).tolist()
    assert draw_weights("auto", "uniform", _Split(CALIBS)) is None
    assert draw_weights("uniform", "camera", _Split(CALIBS)) is None


def test_auto_follows_the_data_and_a_dataset_that_cannot_say_is_refused():
    assert resolve_sampler("auto", "camera") == "camera" and resolve_sampler("camera", "uniform") == "camera"
    torch.testing.assert_close(draw_weights("auto", "camera", _Split(CALIBS)), camera_weights(CALIBS))
    assert sample_calibrations(_Split(CALIBS)) == CALIBS
    with pytest.raises(UserError, match="data.sampler = camera needs"):
        draw_weights("camera", "uniform", torch.utils.data.TensorDataset(torch.zeros(3)))
    with pytest.raises(ValueError, match="one value per sample"):
        EpochBatches(5, 1, weights=torch.ones(4))
