"""A one-camera run with ``model.camera_input = rays``: the maps of its own table reach both networks,
its checkpoint records the camera input, and predict rebuilds the same network from it."""

from __future__ import annotations

import cv2
import numpy as np
import pytest
import torch
from typer.testing import CliRunner

from tests.analytic import SceneDataset
from urdn_cli.cli.main import app
from urdn_cli.errors import UserError
from urdn_cli.lut import get_or_bake
from urdn_cli.nets import load_predictor
from urdn_cli.nets.camera_maps import NUM_CHANNELS, table_maps
from urdn_cli.nets.checkpoint import load_checkpoint
from urdn_cli.train.trainer import TrainData, Trainer

from .train_cameras import camera, rect64, tiny_config


@pytest.fixture(scope="module")
def rays_run(tmp_path_factory):
    """Two steps of a rays run on the 64x32 pinhole (4 analytic scenes)."""
    tmp = tmp_path_factory.mktemp("rays_run")
    cam = rect64()
    data = TrainData(SceneDataset(cam, n=4, seed=1), cam, val=SceneDataset(cam, n=2, seed=2))
    cfg = tiny_config(tmp / "luts", "max_steps=2", "model.camera_input=rays", "validate=true")
    trainer = Trainer(cfg, tmp / "run", data)
    summary = trainer.run()
    return tmp, trainer, summary, data


@pytest.mark.slow
def test_a_rays_run_trains_with_its_tables_maps_and_predict_rebuilds_it(rays_run):
    tmp, trainer, summary, data = rays_run
    assert summary["steps"] == 2 and summary["skipped_steps"] == 0
    assert summary["validation"]["n_images"] == 2  # validation runs the network on its bound maps
    ck = load_checkpoint(tmp / "run" / "checkpoints" / "model.pt")
    assert ck.arch["camera_input"] == "rays" and ck.config["model"]["camera_input"] == "rays"
    assert tuple(ck.models["depth"]["encoder.conv1.weight"].shape) == (64, 3 + NUM_CHANNELS, 7, 7)
    full = load_checkpoint(tmp / "run" / "checkpoints" / "last.pt")
    assert tuple(full.models["pose"]["encoder.conv1.weight"].shape) == (64, 6 + NUM_CHANNELS, 7, 7)
    # the camera channels, zero at the start, were trained: the maps reached both networks
    assert ck.models["depth"]["encoder.conv1.weight"][:, 3:].abs().max() > 0
    assert ck.models["depth"]["decoder.upconv1.4.conv.weight"][:, -NUM_CHANNELS:].abs().max() > 0
    assert full.models["pose"]["encoder.conv1.weight"][:, 6:].abs().max() > 0
    # the bound maps are those of the run's own table, scale by scale
    table = get_or_bake(data.camera, (64, 32), scales=4, folder=tmp / "luts")
    for s, m in enumerate(table_maps(table, 4)):
        assert torch.equal(getattr(trainer.depth.camera_slot, f"s{s}")[0], m)
    # predict rebuilds the network and its camera's maps from the checkpoint alone: the trained output
    x = torch.rand(2, 3, 32, 64, generator=torch.Generator().manual_seed(0))
    pred = load_predictor(tmp / "run" / "checkpoints" / "model.pt")
    net = trainer.depth.eval()
    with torch.no_grad():
        want = net(x)[("metres", 0)]
    torch.testing.assert_close(pred(x), want, rtol=1e-5, atol=1e-6)
    image = tmp / "frame.png"
    cv2.imwrite(str(image), (np.random.default_rng(0).random((32, 64, 3)) * 255).astype(np.uint8))
    r = CliRunner().invoke(app, ["predict", "--checkpoint", str(tmp / "run" / "checkpoints" / "model.pt"),
                                 str(image), "--out", str(tmp / "pred")])
    assert r.exit_code == 0, r.output
    assert any((tmp / "pred").iterdir())


@pytest.mark.slow
def test_resuming_with_another_camera_input_is_one_line(rays_run):
    tmp, _, _, data = rays_run
    cfg = tiny_config(tmp / "luts", "max_steps=3", "model.camera_input=none")
    with pytest.raises(UserError, match=r"trained with camera_input 'rays' \(now 'none'\)"):
        Trainer(cfg, tmp / "run", data, resume=True).run()


def test_a_rays_run_of_several_calibrations_is_refused_before_anything_is_written(tmp_path):
    cam, other = rect64(), camera("rectilinear").scaled(64, 32)
    data = TrainData(SceneDataset(cam, n=4, seed=1), cam, cameras=[cam, other])
    cfg = tiny_config(tmp_path / "luts", "max_steps=2", "model.camera_input=rays")
    with pytest.raises(UserError, match="camera_input = rays trains on one calibration for now, but the split has 2"):
        Trainer(cfg, tmp_path / "run", data).run()
    assert not (tmp_path / "run").exists()


@pytest.mark.slow
def test_a_rays_checkpoint_exports_with_its_cameras_maps_and_a_free_batch(rays_run):
    from urdn_cli.nets.export import export, run_exported

    tmp = rays_run[0]
    ck = load_checkpoint(tmp / "run" / "checkpoints" / "model.pt")
    export(ck, "torchscript", tmp / "rays.pt")  # traced at batch 1, the maps baked in as constants
    x = torch.rand(3, 3, 32, 64, generator=torch.Generator().manual_seed(1))
    got, want = run_exported(tmp / "rays.pt", x), load_predictor(tmp / "run" / "checkpoints" / "model.pt")(x)
    assert got.shape == (3, 1, 32, 64)
    assert float(((got - want).abs() / want.abs()).max()) < 1e-5
