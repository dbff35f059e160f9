"""Cameras of different native sizes train at one network size: every lens and its images scaled to
it, and one warning per aspect ratio the training size stretches."""

from __future__ import annotations

import pytest
import torch

from urdn_cli.data import open_dataset
from urdn_cli.data.camera_concat import CameraConcat
from urdn_cli.train.header import aspect_warnings


def test_one_warning_per_stretched_aspect_ratio():
    assert aspect_warnings((64, 32), (128, 64), [(128, 64), (256, 128)]) == []  # every camera 2:1
    w = aspect_warnings((64, 32), (128, 64), [(128, 64), (96, 96), (48, 48), (193, 192)])
    assert len(w) == 1 and "96x96" in w[0] and "stretched by 2.00" in w[0]  # 48x48 and 193x192: said already
    w = aspect_warnings((64, 32), (64, 64), [(64, 64), (120, 90)])
    assert len(w) == 2 and "64x64" in w[0] and "120x90" in w[1]
    assert aspect_warnings((64, 32), None, [(70, 32)]) == []  # within 10 %


@pytest.fixture(scope="module")
def two_sizes(tmp_path_factory):
    """One lens rendered at 64x32 and one at 48x48 (two one-lens zoos)."""
    from urdn_cli.data.synthetic.lens_zoo import synthesize_zoo
    from urdn_cli.data.synthetic.writer import SynthOptions

    tmp = tmp_path_factory.mktemp("two_sizes")
    out = []
    for size in ((64, 32), (48, 48)):
        z = tmp / f"zoo_{size[0]}x{size[1]}"
        s = synthesize_zoo(SynthOptions(out=z, size=size, sequences=1, frames=4, seed=5, lidar_azimuth_step=1.44), 1)
        out.append(z / s["lenses"][0]["dataset"])
    return out


@pytest.mark.slow  # two small syntheses (~2 s)
def test_cameras_of_two_native_sizes_are_scaled_to_the_one_training_size(two_sizes):
    parts = [(f"lens_{i}", open_dataset(root, kind="train", size=(64, 64))) for i, root in enumerate(two_sizes)]
    native = [p.native_cameras for _, p in parts]
    ds = CameraConcat(parts).at_size((64, 32))
    assert sorted(ds.native.values()) == [(48, 48), (64, 32)]
    a, b = ds.calibrations
    assert (a.width, a.height) == (b.width, b.height) == (64, 32)
    wide = next(iter(native[1].values()))  # the 48x48 lens: x scaled by 64/48, y by 32/48
    assert b.params["cx"] == pytest.approx((wide.params["cx"] + 0.5) * 64 / 48 - 0.5)
    assert b.params["cy"] == pytest.approx((wide.params["cy"] + 0.5) * 32 / 48 - 0.5)
    batch = torch.utils.data.default_collate([ds[i] for i in range(len(ds))])
    assert batch["color"].shape == (len(ds), 3, 3, 32, 64) and batch["calib"].tolist() == [0, 1] * (len(ds) // 2)
    assert aspect_warnings((64, 32), next(iter(ds.native.values())), list(ds.native.values()))[0].startswith(
        "the training size 64x32 has aspect 2.00, the camera 48x48 1.00")
