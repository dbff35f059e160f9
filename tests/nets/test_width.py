"""``model.width``: a channel multiplier of the depth and pose networks (issue 28: the tests train narrow ones).
Width 1 is the paper's network (tests/nets/test_camera_input.py holds its weights bit for bit); 0.25 has a
sixteenth of the weights; a checkpoint records its width and predict, eval and export rebuild it; files
without one are width 1; pretrained weights with another width are one line."""

from __future__ import annotations

import dataclasses

import pytest
import torch

from tests.evaluate.checkpoint_fixture import make_checkpoint
from tests.train.train_cameras import rect64
from urdn_cli.errors import UserError
from urdn_cli.nets import DepthNet, PoseNet
from urdn_cli.nets.camera_maps import NUM_CHANNELS
from urdn_cli.nets.checkpoint import Checkpoint, load_checkpoint
from urdn_cli.nets.encoder import ResnetEncoder, scaled
from urdn_cli.train.config import ConfigError, build


def n_weights(net: torch.nn.Module) -> int:
    return sum(p.numel() for p in net.parameters())


def test_channels_scale_with_width():
    assert [scaled(c, 0.25) for c in (64, 128, 256, 512)] == [16, 32, 64, 128]
    assert scaled(16, 0.0625) == 1 and scaled(3, 0.1) == 1  # never below one channel
    assert ResnetEncoder(18).num_ch_enc == (64, 64, 128, 256, 512)
    assert ResnetEncoder(18, width=0.25).num_ch_enc == (16, 16, 32, 64, 128)
    assert ResnetEncoder(50, width=0.25).num_ch_enc == (16, 64, 128, 256, 512)  # Bottleneck's ×4
    d = DepthNet(18, width=0.25)
    assert d.decoder.num_ch_dec == (4, 8, 16, 32, 64)
    assert DepthNet(18).decoder.num_ch_dec == (16, 32, 64, 128, 256)
    p = PoseNet(18, width=0.25)
    assert p.encoder.conv1.weight.shape == (16, 6, 7, 7) and p.decoder.conv1.weight.shape == (64, 64, 3, 3)


def test_a_quarter_width_has_about_a_sixteenth_of_the_weights():
    for full, narrow in ((DepthNet(18), DepthNet(18, width=0.25)), (PoseNet(18), PoseNet(18, width=0.25))):
        ratio = n_weights(narrow) / n_weights(full)
        assert 1 / 17 < ratio < 1 / 15, ratio  # channels², less the first conv's fixed 3 inputs
    assert 17.0e6 < n_weights(DepthNet(18)) < 18.0e6 and 12.0e6 < n_weights(PoseNet(18)) < 13.0e6


def test_narrow_networks_give_the_shapes_of_the_wide_ones():
    x = torch.rand(2, 3, 64, 96)
    with torch.no_grad():
        maps = [torch.zeros(1, NUM_CHANNELS, 64 >> s, 96 >> s) for s in range(4)]
        out = DepthNet(18, width=0.25, camera_input="rays").eval()(x, maps)
        aa, t = PoseNet(18, width=0.25).eval()(torch.rand(2, 6, 64, 96))
    assert [tuple(out[("metres", s)].shape) for s in range(4)] == [(2, 1, 64, 96)] * 4
    assert [tuple(out[("sigmoid", s)].shape) for s in range(4)] == [(2, 1, 64 >> s, 96 >> s) for s in range(4)]
    assert aa.shape == t.shape == (2, 3)
    assert torch.isfinite(out[("metres", 0)]).all() and float(out[("metres", 0)].min()) > 0


def test_a_checkpoint_records_its_width_and_rebuilds_that_network(tmp_path):
    cam = rect64()
    path = make_checkpoint(tmp_path / "narrow.pt", cam, size=(64, 32), width=0.25)
    ck = load_checkpoint(path)
    assert ck.arch["width"] == 0.25
    net = ck.depth_net()
    assert net.encoder.num_ch_enc == (16, 16, 32, 64, 128)
    torch.manual_seed(0)
    same = DepthNet(18, depth_range=(0.1, 100.0), width=0.25).eval()
    x = torch.rand(1, 3, 32, 64)
    with torch.no_grad():
        assert torch.equal(net(x)[("metres", 0)], same(x)[("metres", 0)])
    # a file from before model.width (no arch.width) is the full network, as it always was (read from its dict:
    # the full network's file is 70 MB)
    old = torch.load(path, weights_only=True)
    del old["arch"]["width"]
    old["models"]["depth"] = DepthNet(18, depth_range=(0.1, 100.0)).state_dict()
    assert Checkpoint.from_dict(old).arch["width"] == 1.0
    assert Checkpoint.from_dict(old).depth_net().encoder.num_ch_enc == (64, 64, 128, 256, 512)


def test_a_width_that_does_not_fit_the_weights_is_one_line(tmp_path):
    ck = load_checkpoint(make_checkpoint(tmp_path / "narrow.pt", rect64(), size=(64, 32), width=0.25))
    wrong = dataclasses.replace(ck, arch={**ck.arch, "width": 0.5}).save(tmp_path / "wrong.pt")
    with pytest.raises(UserError, match=r"the depth weights do not fit the architecture: encoder\.conv1\.weight "
                                        r"is \(16, 3, 7, 7\), the network has \(32, 3, 7, 7\)"):
        load_checkpoint(wrong).depth_net()
    for bad in (0.0, "wide", True, 100.0):
        dataclasses.replace(ck, arch={**ck.arch, "width": bad}).save(tmp_path / "bad.pt")
        with pytest.raises(UserError, match=r"arch\.width must be a number in \[0\.0625, 4\], got"):
            load_checkpoint(tmp_path / "bad.pt")


def test_pretrained_weights_need_full_width():
    with pytest.raises(ConfigError) as e:
        build("paper", sets=["model.width=0.25"])  # the paper preset starts from ImageNet
    assert str(e.value) == ("model.pretrained = 'imagenet' needs model.width = 1 (pretrained ResNet weights have the "
                            "full channel counts), got model.width = 0.25; set model.pretrained = \"\" to train the "
                            "narrow network from scratch")
    with pytest.raises(ConfigError, match="model.pose_pretrained = 'r18.pth' needs model.width = 1"):
        build("tiny", sets=["model.width=0.5", 'model.pose_pretrained="r18.pth"'])
    assert build("paper", sets=["model.width=0.25", 'model.pretrained=""']).model.width == 0.25
    assert build("tiny", sets=["model.width=1", 'model.pretrained="imagenet"']).model.pretrained == "imagenet"
    for bad, why in (("0.03", "must be >= 0.0625"), ("5", "must be at most 4"), ("wide", "must be float")):
        with pytest.raises(ConfigError, match=f"model.width {why}" if "float" not in why else "model.width must"):
            build("tiny", sets=[f"model.width={bad}"])
