"""Serving a checkpoint on a camera it never trained on (``nets/deploy.py``): what a camera-blind one
refuses, and the camera maps a camera-conditioned one gets, from training's own content-keyed table."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from tests.evaluate.camera_checkpoint import make_camera_checkpoint
from urdn_cli.data.synthetic.lens_zoo import draw_lenses
from urdn_cli.errors import UserError
from urdn_cli.lut import auto_path, get_or_bake
from urdn_cli.nets import load_predictor
from urdn_cli.nets.camera_maps import CHANNELS, table_maps
from urdn_cli.nets.checkpoint import load_checkpoint
from urdn_cli.nets.deploy import ServedCameras, batch_maps, blind_problem, check_blind, families, pixel_aspect
from urdn_cli.train.camera_input import CameraBank

SIZE = (64, 32)
pytestmark = pytest.mark.slow  # checkpoints of a ResNet-18 and table bakes (~1-3 s each)


@pytest.fixture(scope="module")
def lenses():
    """One lens of each family at 64x48, by family name."""
    return {x.family: x.camera for x in draw_lenses(6, (64, 48), seed=0)}


@pytest.fixture(scope="module")
def ckpts(tmp_path_factory, lenses):
    tmp = tmp_path_factory.mktemp("deploy")
    poly = lenses["polynomial"]
    return {"rays": make_camera_checkpoint(tmp / "rays.pt", poly, SIZE, "rays"),
            "blind": make_camera_checkpoint(tmp / "blind.pt", poly, SIZE, "none"),
            "blind2": make_camera_checkpoint(tmp / "blind2.pt", poly, SIZE, "none",
                                             cameras=[poly, lenses["eucm"]])}


def test_a_blind_checkpoint_refuses_another_lens_family_and_a_stretched_size(ckpts, lenses):
    ck = load_checkpoint(ckpts["blind"])
    poly, kb = lenses["polynomial"], lenses["kannala_brandt"]
    assert families(ck) == ["polynomial"]
    assert "cannot serve a kannala_brandt camera (another lens family)" in blind_problem(ck, kb)
    # another calibration of its family (focal +10 %) is served (predict warns about it)
    assert blind_problem(ck, poly.with_params(k1=poly.params["k1"] * 1.1)) is None
    # the same lens cut to a 32x48 window: squeezed into 64x32 its pixels are 0.5:1 of the training ones
    narrow = poly.cropped(16, 0, 32, 48)
    assert pixel_aspect(narrow, SIZE) == pytest.approx(pixel_aspect(poly, SIZE) / 2, rel=1e-12)
    assert "cannot take a 32x48 polynomial camera" in blind_problem(ck, narrow)
    # one checkpoint of several families serves each of them
    assert families(load_checkpoint(ckpts["blind2"])) == ["eucm", "polynomial"]
    assert blind_problem(load_checkpoint(ckpts["blind2"]), lenses["eucm"]) is None


def test_check_blind_is_one_line_naming_the_file_or_a_warning_with_any_camera(ckpts, lenses, tmp_path):
    ck = load_checkpoint(ckpts["blind"])
    where = tmp_path / "lens.yaml"
    with pytest.raises(UserError) as e:
        check_blind(ck, lenses["double_sphere"], where, any_camera=False)
    msg = str(e.value)
    assert msg.startswith(f"{where}: ") and "\n" not in msg and "double_sphere" in msg and "--any-camera" in msg
    warning = check_blind(ck, lenses["double_sphere"], where, any_camera=True)
    assert "a baseline, not a deployment" in warning and "trained on polynomial" in warning
    # a camera-conditioned checkpoint serves every lens: nothing to refuse or warn
    assert check_blind(load_checkpoint(ckpts["rays"]), lenses["double_sphere"], where, any_camera=False) is None


def test_an_unseen_cameras_maps_are_trainings_own_table_under_its_content_key(ckpts, lenses, tmp_path):
    pred = load_predictor(ckpts["rays"])
    served = ServedCameras(pred, tmp_path / "luts")
    ds = lenses["double_sphere"]
    maps = served.maps(ds)
    # the table file is training's content-keyed one for that camera at the network's size and scales
    want_file = auto_path(ds, SIZE, 4, tmp_path / "luts")
    assert served.tables == [str(want_file)] and want_file.is_file()
    lut = get_or_bake(ds, SIZE, scales=4, folder=tmp_path / "luts")
    bank = CameraBank([ds], SIZE, 4, tmp_path / "luts", "cpu")  # what a run training on this lens binds
    for s, (m, t, b) in enumerate(zip(maps, table_maps(lut, 4), bank.maps(ds), strict=True)):
        assert m.shape == (1, len(CHANNELS), SIZE[1] >> s, SIZE[0] >> s)
        assert torch.equal(m[0], t) and torch.equal(m, b)
    assert served.maps(ds) is maps and served.tables == [str(want_file)]  # baked or read once
    # r_z of the same table: 0 where it has no ray
    rz = served.ray_z(ds)
    np.testing.assert_array_equal(rz, np.where(lut.valid(0), lut.rays(0)[..., 2], 0).astype(np.float32))
    # the checkpoint's own camera (at its native size too) is the bound maps: no table written
    own = ServedCameras(pred, tmp_path / "own")
    poly = lenses["polynomial"]
    bound = pred.net.camera_slot.get()
    assert all(a is b for a, b in zip(own.maps(poly), bound, strict=True))
    assert own.tables == [] and not (tmp_path / "own").exists()


def test_the_maps_change_a_camera_conditioned_prediction(ckpts, lenses, tmp_path):
    pred = load_predictor(ckpts["rays"])
    served = ServedCameras(pred, tmp_path / "luts")
    x = torch.rand(2, 3, SIZE[1], SIZE[0], generator=torch.Generator().manual_seed(0))
    own = pred(x)
    assert torch.equal(pred(x, served.maps(lenses["polynomial"])), own)
    other = pred(x, served.maps(lenses["double_sphere"]))
    assert (other - own).abs().max() > 1e-3
    # a batch of two cameras is each image with its own camera's maps
    mixed = pred(x, batch_maps([served.maps(lenses["polynomial"]), served.maps(lenses["double_sphere"])]))
    torch.testing.assert_close(mixed[0], own[0], rtol=1e-5, atol=1e-6)
    torch.testing.assert_close(mixed[1], other[1], rtol=1e-5, atol=1e-6)
