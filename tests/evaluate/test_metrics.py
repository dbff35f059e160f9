"""compute_errors against a hand computation and against Monodepth2's formulas."""

import math

import numpy as np
import pytest

from urdn_cli.evaluate import compute_errors, mean_errors

from . import monodepth2_reference as md2


def test_hand_computed_values():
    gt = np.array([1.0, 2.0, 4.0, 10.0])
    pred = np.array([1.2, 1.0, 4.0, 13.0])
    e = compute_errors(gt, pred)
    # |gt−pred|/gt = 0.2, 0.5, 0, 0.3           -> abs_rel = 1.0/4 = 0.25
    # (gt−pred)²   = 0.04, 1, 0, 9              -> rmse = sqrt(10.04/4)
    # (gt−pred)²/gt = 0.04, 0.5, 0, 0.9         -> sq_rel = 1.44/4 = 0.36
    # max ratio    = 1.2, 2, 1, 1.3   -> a1: 1.2, 1 < 1.25 -> 0.5; a2 (< 1.5625): 0.75; a3 (< 1.953125): 0.75
    logs = [math.log(1 / 1.2), math.log(2.0), 0.0, math.log(10 / 13)]
    assert e["abs_rel"] == pytest.approx(0.25, abs=1e-12)
    assert e["sq_rel"] == pytest.approx(0.36, abs=1e-12)
    assert e["rmse"] == pytest.approx(math.sqrt(10.04 / 4), abs=1e-12)
    assert e["rmse_log"] == pytest.approx(math.sqrt(sum(x * x for x in logs) / 4), abs=1e-12)
    assert (e["a1"], e["a2"], e["a3"]) == (0.5, 0.75, 0.75)


def test_perfect_prediction():
    gt = np.linspace(1, 80, 50)
    e = compute_errors(gt, gt.copy())
    assert e == {"abs_rel": 0.0, "sq_rel": 0.0, "rmse": 0.0, "rmse_log": 0.0, "a1": 1.0, "a2": 1.0, "a3": 1.0}


def test_threshold_is_strict():
    gt = np.array([1.0, 1.0])
    e = compute_errors(gt, np.array([1.25, 0.8]))  # 1.25 exactly and 1/0.8 = 1.25: not < 1.25
    assert e["a1"] == 0.0 and e["a2"] == 1.0


def test_equals_monodepth2_formulas_random():
    rng = np.random.default_rng(0)
    gt = rng.uniform(1, 80, 5000)
    pred = gt * rng.lognormal(0, 0.2, gt.size)
    ours = compute_errors(gt, pred)
    ref = md2.compute_errors(gt, pred)
    np.testing.assert_allclose([ours[k] for k in ours], ref, rtol=0, atol=1e-12)


def test_mean_errors_is_per_image_average():
    a = {"abs_rel": 0.1, "sq_rel": 1, "rmse": 2, "rmse_log": 0.2, "a1": 0.5, "a2": 0.7, "a3": 1.0}
    b = {"abs_rel": 0.3, "sq_rel": 3, "rmse": 4, "rmse_log": 0.4, "a1": 0.9, "a2": 0.9, "a3": 1.0}
    m = mean_errors([a, b])
    assert m["abs_rel"] == pytest.approx(0.2) and m["rmse"] == pytest.approx(3) and m["a1"] == pytest.approx(0.7)


@pytest.mark.parametrize("gt,pred", [([], []), ([1.0], [1.0, 2.0]), ([0.0], [1.0]), ([np.nan], [1.0])])
def test_rejects_bad_input(gt, pred):
    with pytest.raises(ValueError):
        compute_errors(np.array(gt), np.array(pred))


def test_nan_prediction_gives_nan_like_monodepth2():
    gt, pred = np.array([1.0, 2.0]), np.array([1.0, np.nan])
    e = compute_errors(gt, pred)
    ref = md2.compute_errors(gt, pred)
    assert np.isnan(e["rmse"]) and np.isnan(e["abs_rel"]) and e["a1"] == ref[4] == 0.5


def test_best_constant_minimises_monodepth2s_image_averaged_abs_rel():
    """The floor of the demo's table: per-image mean, then mean over images, as Monodepth2 averages;
    checked against a brute-force search over c."""
    from urdn_cli.evaluate.pipeline import best_constant

    rng = np.random.default_rng(4)
    gts = [rng.uniform(2, 60, 500), rng.uniform(1, 8, 40), np.array([10.0, 12.0])]

    def f(c):
        return np.mean([np.mean(np.abs(c - g) / g) for g in gts])

    got = best_constant(gts)
    grid = np.linspace(0.5, 60, 20001)
    brute = min(f(c) for c in grid)
    assert got["abs_rel"] == pytest.approx(f(got["value_m"]), rel=1e-12)
    assert got["abs_rel"] <= brute + 1e-9
    # by hand: one image [1, 2, 4], weights 1/g = 1, 1/2, 1/4: the weight of 1 alone is more than half,
    # so c = 1, abs_rel = (0 + 1/2 + 3/4)/3 (c = 2 would give (1 + 0 + 1/2)/3)
    one = best_constant([np.array([1.0, 2.0, 4.0])])
    assert one["value_m"] == 1.0 and one["abs_rel"] == pytest.approx((0 + 1 / 2 + 3 / 4) / 3)


def test_one_best_constant_for_eval_and_validation():
    """Training's validation reports the floor through the same function as ``urdn eval`` (weighted per
    image), and its a1 is the Eigen a1 of the constant prediction averaged over images."""
    import inspect

    from urdn_cli.evaluate import metrics, pipeline
    from urdn_cli.train import validate

    assert pipeline.best_constant is metrics.best_constant
    assert not hasattr(validate, "best_constant") and "metrics import best_constant" in inspect.getsource(validate)
    gts = [np.array([1.0, 2.0, 4.0]), np.array([30.0, 31.0, 29.0, 50.0, 3.0])]
    got = metrics.best_constant(gts)
    c = got["value_m"]
    ref = np.mean([metrics.compute_errors(g, np.full_like(g, c))["a1"] for g in gts])
    assert got["a1"] == pytest.approx(ref, rel=1e-12)
    # the 1/N_i weights matter: one near pixel outweighs a 20-pixel image per image, not per pixel
    gts = [np.array([0.5]), np.linspace(1.0, 1.5, 20)]
    g = np.concatenate(gts)
    assert metrics.best_constant(gts)["value_m"] == 0.5 and metrics.weighted_median(g, 1.0 / g) > 1.0
