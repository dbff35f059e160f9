"""Strict JSON everywhere (issue 25, part A): every JSON urdn prints or writes parses under a strict
parser; a figure that does not exist or is not finite is ``null`` (``urdn_cli/strictjson.py``)."""

from __future__ import annotations

import json
import shutil

import h5py
import numpy as np
import pytest

from urdn_cli import lut
from urdn_cli.cameras import create
from urdn_cli.strictjson import dumps, jsonable

from .harness import Untouched, invoke


def strict(text: str):
    """``json.loads`` that refuses NaN, Infinity and -Infinity (as jq, JavaScript and Go do)."""
    def refuse(name):
        raise ValueError(f"not JSON: {name}")

    return json.loads(text, parse_constant=refuse)


def test_the_strict_parser_refuses_what_python_writes_by_default():
    """The control: this test's parser does refuse Python's default output for NaN."""
    with pytest.raises(ValueError, match="not JSON: NaN"):
        strict(json.dumps({"x": float("nan")}))


def test_dumps_writes_null_for_every_non_finite_figure():
    data = {"nan": float("nan"), "inf": float("inf"), "ninf": -np.inf, "f32": np.float32("nan"),
            "arr": np.array([1.5, np.nan, np.inf], np.float32), "ok": np.float64(2.5), "n": np.int64(3),
            "t": (1.0, float("nan")), "nested": [{"v": np.float16("inf")}], 7: "key", "b": np.bool_(True)}
    assert strict(dumps(data)) == {"nan": None, "inf": None, "ninf": None, "f32": None, "arr": [1.5, None, None],
                                   "ok": 2.5, "n": 3, "t": [1.0, None], "nested": [{"v": None}], "7": "key",
                                   "b": True}
    assert jsonable(float("nan")) is None and jsonable(1e308) == 1e308


def test_dumps_refuses_an_object_it_cannot_write():
    with pytest.raises(TypeError):
        dumps({"x": object()})


@pytest.fixture(scope="module")
def good(tmp_path_factory):
    cam = create("rectilinear", width=64, height=32, fx=36.0, fy=36.0, cx=31.5, cy=15.5, name="rect64")
    return lut.save(lut.bake(cam, (64, 32), scales=2), tmp_path_factory.mktemp("good") / "t.h5")


def test_lut_info_json_without_a_valid_pixel_is_strict(good, tmp_path):
    """No valid pixel at scale 1: its maximum incidence angle does not exist (before: bare NaN)."""
    path = tmp_path / "t.h5"
    shutil.copyfile(good, path)
    with h5py.File(path, "a") as f:
        f["scale_1/valid"][...] = False
    with Untouched(tmp_path) as u:
        r = invoke("lut", "info", path, "--json")
    assert r.exit_code == 0, r.stderr
    d = strict(r.stdout)
    assert d["scales"][1]["max_incidence_deg"] is None and d["scales"][1]["valid_fraction"] == 0.0
    assert d["scales"][0]["max_incidence_deg"] == pytest.approx(np.degrees(np.arctan(np.hypot(31.5, 15.5) / 36)),
                                                                abs=0.2)
    u.assert_unchanged()


def test_lut_check_json_with_nan_rays_and_no_roundtrip_figure_is_strict(good, tmp_path):
    """NaN rays and a missing ``roundtrip_max_px``: check fails (exit 1) and its JSON says null."""
    path = tmp_path / "t.h5"
    shutil.copyfile(good, path)
    with h5py.File(path, "a") as f:
        f["scale_0/rays"][0, 0] = [np.nan, np.inf, 1]
        del f["scale_0"].attrs["roundtrip_max_px"]
    with Untouched(tmp_path) as u:
        r = invoke("lut", "check", path, "--json")
    assert r.exit_code == 1, r.stderr
    d = strict(r.stdout)
    assert d["ok"] is False and d["scales"][0]["roundtrip_max_px"] is None
    failed = {c["name"] for c in d["checks"] if not c["ok"]}
    assert {"scale_0/norms", "scale_0/roundtrip"} <= failed
    u.assert_unchanged()


def test_print_json_is_strict(capsys):
    """The one printer of every ``--json`` (predict's ``"min": NaN`` of a NaN checkpoint went through it)."""
    from urdn_cli.cli.common import print_json

    print_json({"depth": {"min": np.float32("nan"), "max": float("inf"), "mean": np.float64(1.25)}})
    assert strict(capsys.readouterr().out) == {"depth": {"min": None, "max": None, "mean": 1.25}}


def test_eval_report_and_metrics_jsonl_are_strict(tmp_path):
    from urdn_cli.evaluate.report import write_report
    from urdn_cli.train.logging import RunLog, scalars

    path = write_report({"metrics": {"abs_rel": float("nan"), "a1": np.float32(0.5)}}, tmp_path / "r.json")
    assert strict(path.read_text()) == {"metrics": {"abs_rel": None, "a1": 0.5}}
    log = RunLog(tmp_path, tensorboard=False)
    log.write({"step": 1, "loss": float("nan"), "lr": np.float32(1e-4)})
    (line,) = (tmp_path / "metrics.jsonl").read_text().splitlines()
    rec = strict(line)
    assert rec["loss"] is None and rec["lr"] == pytest.approx(1e-4)
    assert scalars(rec) == {"train/lr": pytest.approx(1e-4)}  # a null figure is no TensorBoard scalar
