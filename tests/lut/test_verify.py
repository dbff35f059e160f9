"""``check`` catches tampered files and other calibrations."""

from __future__ import annotations

import h5py
import numpy as np
import pytest

from urdn_cli import lut
from urdn_cli.lut import store

from .fixtures import kitti02, woodscape_fv


@pytest.fixture()
def path(tmp_path):
    return lut.save(lut.bake(kitti02(), (152, 56), scales=3), tmp_path / "t.h5")


def failed(report) -> list[str]:
    return [c.name for c in report.failures]


def test_fresh_table_passes(path):
    report = lut.check(path)
    assert report.ok, report.failures
    names = [c.name for c in report.checks]
    assert names[:2] == ["sha256", "model"]
    assert {f"scale_{s}/{k}" for s in range(3) for k in ("size", "norms", "roundtrip", "recompute")} <= set(names)
    assert len(report.scales) == 3
    assert lut.check(path, kitti02()).ok                      # native calibration given
    assert lut.check(path, kitti02().scaled(152, 56)).ok      # training camera given


def test_rotated_ray_keeps_unit_norm_but_fails_roundtrip_and_recompute(path):
    with h5py.File(path, "a") as f:
        rays = f["scale_1/rays"][()]
        x, y, z = rays[10, 20].astype(np.float64)
        a = 1e-3  # rotate by 1 mrad about the y axis: ~0.07 px at this scale
        rays[10, 20] = [np.cos(a) * x + np.sin(a) * z, y, -np.sin(a) * x + np.cos(a) * z]
        f["scale_1/rays"][...] = rays
    assert failed(lut.check(path)) == ["scale_1/roundtrip", "scale_1/recompute"]


def test_denormalised_ray_fails_norms(path):
    with h5py.File(path, "a") as f:
        f["scale_0/rays"][5, 5] = f["scale_0/rays"][5, 5] * np.float32(1.001)
    assert "scale_0/norms" in failed(lut.check(path))


def test_nan_ray_fails(path):
    with h5py.File(path, "a") as f:
        f["scale_2/rays"][0, 0] = [np.nan, 0, 1]
    assert "scale_2/norms" in failed(lut.check(path))


def test_flipped_valid_bit_fails_recompute(path):
    with h5py.File(path, "a") as f:
        f["scale_0/valid"][3, 3] = False
    report = lut.check(path)
    assert failed(report) == ["scale_0/recompute"]
    assert "1 valid-mask differences" in report.failures[0].detail


def test_edited_calibration_fails_sha(path):
    with h5py.File(path, "a") as f:
        f.attrs["calibration"] = f.attrs["calibration"].replace("959.791", "959.7")
    report = lut.check(path)
    assert "sha256" in failed(report)
    # the rays were solved for fx=959.791, not the edited 959.7
    assert "scale_0/recompute" in failed(report)


def test_consistently_edited_calibration_fails_recompute(path):
    """Someone edits the calibration and recomputes the sha: the rays no longer fit it."""
    with h5py.File(path, "a") as f:
        text = f.attrs["calibration"].replace("-0.3691481", "-0.36")
        f.attrs["calibration"] = text
        f.attrs["calibration_sha256"] = store.sha256_text(text)
    bad = failed(lut.check(path))
    assert "sha256" not in bad
    assert {"scale_0/roundtrip", "scale_0/recompute"} <= set(bad)


def test_another_calibration_given(path):
    other = kitti02().with_params(cx=690.0)
    report = lut.check(path, other)
    assert "calibration" in failed(report)
    detail = next(c.detail for c in report.failures if c.name == "calibration")
    assert "parameter cx" in detail
    assert "scale_0/recompute" in failed(report)
    assert "calibration" in failed(lut.check(path, woodscape_fv()))


def test_tampered_roundtrip_attribute(path):
    with h5py.File(path, "a") as f:
        f["scale_1"].attrs["roundtrip_max_px"] = 0.0
    assert failed(lut.check(path)) == ["scale_1/roundtrip"]


def test_wrong_size_attribute_and_model(path):
    with h5py.File(path, "a") as f:
        f["scale_2"].attrs["size"] = [39, 14]
        f.attrs["model"] = "kannala_brandt"
    assert set(failed(lut.check(path))) == {"model", "scale_2/size"}
