"""A one-camera run with ``model.camera_input = rays``: the maps of its own table reach both networks,
its checkpoint records the camera input, and predict rebuilds the same network from it."""

from __future__ import annotations

import cv2
import numpy as np
import pytest
import torch
from typer.testing import CliRunner

from tests.analytic import SceneDataset
from tests.disk import TEST_WIDTH
from urdn_cli.cameras import create
from urdn_cli.cli.main import app
from urdn_cli.errors import UserError
from urdn_cli.lut import bake, get_or_bake
from urdn_cli.nets import load_predictor
from urdn_cli.nets.camera_maps import NUM_CHANNELS, table_maps
from urdn_cli.nets.checkpoint import load_checkpoint
from urdn_cli.nets.encoder import scaled
from urdn_cli.train.camera_input import CameraBank
from urdn_cli.train.trainer import Trainer
from urdn_cli.train.training_data import TrainData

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
    stem = scaled(64, TEST_WIDTH)  # the first conv's 64 channels at the tests' width (tests/disk.py)
    assert tuple(ck.models["depth"]["encoder.conv1.weight"].shape) == (stem, 3 + NUM_CHANNELS, 7, 7)
    full = load_checkpoint(tmp / "run" / "checkpoints" / "last.pt")
    assert tuple(full.models["pose"]["encoder.conv1.weight"].shape) == (stem, 6 + NUM_CHANNELS, 7, 7)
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


class Mixed(torch.utils.data.Dataset):
    """Items alternating between datasets of several cameras, each with its ``calib`` index into
    ``calibrations`` (as a many-calibration MonoDataset)."""

    def __init__(self, parts, cameras):
        self.parts, self.calibrations, self.has_odometry = parts, cameras, True

    def __len__(self):
        return sum(len(p) for p in self.parts)

    def __getitem__(self, i):
        k = i % len(self.parts)
        return {**self.parts[k][i // len(self.parts)], "calib": k}


def _fisheye():
    return create("double_sphere", 64, 32, name="ds", fx=16.0, fy=16.0, cx=31.5, cy=15.5, xi=-0.18, alpha=0.59)


def test_the_camera_bank_gives_each_sample_and_each_validation_image_its_own_maps(tmp_path):
    a, b, unseen = rect64(), _fisheye(), camera("eucm").scaled(64, 32)
    bank = CameraBank([a, b], (64, 32), 4, tmp_path / "luts", "cpu")
    assert bank.per_sample
    own = {c.name: table_maps(bake(c, (64, 32), scales=4), 4) for c in (a, b, unseen)}
    got = bank.for_batch(torch.tensor([1, 0, 1]))
    for s in range(4):
        assert tuple(got[s].shape) == (3, NUM_CHANNELS, 32 >> s, 64 >> s)
        for j, name in enumerate(("ds", "rect64", "ds")):
            assert torch.equal(got[s][j], own[name][s])
    val = Mixed([SceneDataset(unseen, n=1, seed=4)], [unseen])  # a camera the run never trained on
    maps = bank.for_item(val)(val[0])
    assert all(torch.equal(maps[s][0], own["eucm"][s]) for s in range(4))
    one = CameraBank([a, a], (64, 32), 4, tmp_path / "luts", "cpu")  # one geometry: the bound maps serve
    assert not one.per_sample and one.for_batch(torch.tensor([0, 1])) is one.train[0]


@pytest.mark.slow
def test_the_objective_hands_each_sample_its_maps_in_a_mixed_batch(tmp_path):
    from urdn_cli.nets import DepthNet, PoseNet
    from urdn_cli.train.objective import ObjectiveSettings, run_networks
    from urdn_cli.train.trainer import collate

    a, b = rect64(), _fisheye()
    bank = CameraBank([a, b], (64, 32), 4, tmp_path / "luts", "cpu")
    torch.manual_seed(0)
    depth, pose = DepthNet(18, camera_input="rays", init_depth=10.0).eval(), PoseNet(18, camera_input="rays").eval()
    with torch.no_grad():  # weights on the maps, so that the camera changes the answer
        for w in (depth.encoder.conv1.weight, pose.encoder.conv1.weight,
                  *(depth.decoder.upconv1[4 - s].conv.weight for s in range(4))):
            w[:, -NUM_CHANNELS:] = 0.05
    batch = collate([SceneDataset(a, n=1, seed=1)[0], SceneDataset(b, n=1, seed=2)[0]])
    batch["camera_maps"] = bank.for_batch(torch.tensor([0, 1]))
    with torch.no_grad():
        out, poses = run_networks(batch, depth, pose, ObjectiveSettings())
        for j, maps in enumerate(bank.train):
            frames = batch["color_aug"][j:j + 1]
            alone = depth(frames[:, 1], maps)[("metres", 0)]
            torch.testing.assert_close(out[("metres", 0)][1 * 2 + j], alone[0],  # frame t of sample j (3B stack)
                                       rtol=1e-5, atol=1e-5)
            aa, _ = pose(torch.cat([frames[:, 0], frames[:, 1]], 1), maps)
            torch.testing.assert_close(poses.raw[0][j], aa[0], rtol=1e-4, atol=1e-7)
        other = depth(batch["color_aug"][1:2, 1], bank.train[0])[("metres", 0)]  # the other camera's maps
    assert (other[0] - out[("metres", 0)][3]).abs().max() > 1e-3


@pytest.mark.slow
def test_a_rays_run_of_two_calibrations_trains_and_validates_on_an_unseen_camera(tmp_path):
    a, b, unseen = rect64(), _fisheye(), camera("eucm").scaled(64, 32)
    data = Mixed([SceneDataset(a, n=2, seed=2), SceneDataset(b, n=2, seed=3)], [a, b])
    val = Mixed([SceneDataset(unseen, n=2, seed=4)], [unseen])
    cfg = tiny_config(tmp_path / "luts", "max_steps=1", "model.camera_input=rays", "validate=true")
    trainer = Trainer(cfg, tmp_path / "run", TrainData(data, a, val=val, cameras=[a, b]))
    summary = trainer.run()
    assert summary["steps"] == 1 and summary["skipped_steps"] == 0
    assert summary["validation"]["n_images"] == 2
    assert trainer.camera_bank.per_sample and len(trainer.camera_bank._by_sha) == 3  # a, b and the unseen eucm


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
