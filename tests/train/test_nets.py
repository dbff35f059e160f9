"""Networks: shapes, ICNR, output scaling, pretrained loading, pose geometry."""

from __future__ import annotations

import numpy as np
import pytest
import torch
from scipy.spatial.transform import Rotation

from urdn_cli.nets import (
    DepthNet,
    PoseNet,
    ResnetEncoder,
    default_output,
    depth_to_distance,
    distance_to_depth,
    invert_pose,
    pose_matrix,
    sigmoid_to_metres,
)
from urdn_cli.nets.depth_decoder import SubPixelUp, icnr_
from urdn_cli.nets.output import metres_to_sigmoid


@pytest.mark.parametrize(
    "layers,channels", [(18, (64, 64, 128, 256, 512)), (34, (64, 64, 128, 256, 512)), (50, (64, 256, 512, 1024, 2048))]
)
def test_encoder_features(layers, channels):
    enc = ResnetEncoder(layers)
    assert enc.num_ch_enc == channels
    with torch.no_grad():
        f = enc(torch.rand(1, 3, 64, 96))
    assert [tuple(x.shape[1:]) for x in f] == [
        (c, 64 // 2 ** (i + 1), 96 // 2 ** (i + 1)) for i, c in enumerate(channels)
    ]


def test_depth_net_outputs_four_scales_at_full_resolution():
    net = DepthNet(18, "distance", (0.1, 100.0))
    with torch.no_grad():
        out = net(torch.rand(2, 3, 64, 96))
    for s in range(4):
        assert out[("sigmoid", s)].shape == (2, 1, 64 // 2**s, 96 // 2**s)
        assert out[("metres", s)].shape == (2, 1, 64, 96)
        assert float(out[("metres", s)].min()) >= 0.1 and float(out[("metres", s)].max()) <= 100.0
    assert not any(isinstance(m, torch.nn.BatchNorm2d) for m in net.decoder.modules())
    assert sum(isinstance(m, torch.nn.PixelShuffle) for m in net.decoder.modules()) == 5
    plain = DepthNet(18, "depth", super_resolution=False)
    assert not any(isinstance(m, torch.nn.PixelShuffle) for m in plain.decoder.modules())
    # biases start the network near 10 m
    assert float(out[("metres", 0)].median()) == pytest.approx(10.0, rel=0.5)


def test_icnr_start_is_nearest_neighbour_upsampling():
    torch.manual_seed(0)
    up = SubPixelUp(8)
    x = torch.randn(1, 8, 5, 7)
    y = up.shuffle(up.conv(x))  # before the activation
    blocks = y.view(1, 8, 5, 2, 7, 2)
    torch.testing.assert_close(blocks, blocks[:, :, :, :1, :, :1].expand_as(blocks))  # each 2×2 block constant
    w = torch.empty(12, 3, 3, 3)
    icnr_(w, 2)
    torch.testing.assert_close(w[0::4], w[3::4])
    with pytest.raises(ValueError):
        icnr_(torch.empty(6, 3, 3, 3), 2)


def test_sigmoid_to_metres_closed_forms():
    s = torch.tensor([0.0, 0.5, 1.0])
    d = sigmoid_to_metres(s, "depth", 0.1, 100.0)
    torch.testing.assert_close(d, torch.tensor([100.0, 1 / (0.01 + 0.5 * 9.99), 0.1]))
    r = sigmoid_to_metres(s, "distance", 0.1, 100.0)
    torch.testing.assert_close(r, torch.tensor([0.1, 50.05, 100.0]))
    torch.testing.assert_close(metres_to_sigmoid(d, "depth"), s)
    torch.testing.assert_close(metres_to_sigmoid(r, "distance"), s)
    with pytest.raises(ValueError):
        sigmoid_to_metres(s, "depth", 5.0, 1.0)
    assert default_output("polynomial") == "distance" and default_output("double_sphere") == "distance"
    assert default_output("brown_conrady") == "depth" and default_output("pinhole") == "depth"


def test_depth_distance_conversion():
    rays = torch.tensor([[[0.0, 0.0, 1.0], [0.6, 0.0, 0.8], [1.0, 0.0, 0.0]]])
    dist = torch.tensor([[[[2.0, 5.0, 3.0]]]])
    z = distance_to_depth(dist, rays)
    torch.testing.assert_close(z, torch.tensor([[[[2.0, 4.0, 0.0]]]]))
    torch.testing.assert_close(depth_to_distance(z, rays), torch.tensor([[[[2.0, 5.0, 0.0]]]]))


def test_pose_matrix_matches_scipy_and_inverts():
    aa = torch.tensor([[0.1, -0.2, 0.3], [0.0, 0.0, 0.0], [1e-6, 0.0, 0.0]], dtype=torch.float64)
    t = torch.tensor([[1.0, 2.0, 3.0], [0.0, 0.0, 1.0], [0.0, 0.0, 0.0]], dtype=torch.float64)
    T = pose_matrix(aa, t)
    np.testing.assert_allclose(T[:, :3, :3].numpy(), Rotation.from_rotvec(aa.numpy()).as_matrix(), atol=1e-12)
    np.testing.assert_allclose(T[:, :3, 3].numpy(), t.numpy())
    I = T @ invert_pose(T)
    np.testing.assert_allclose(I.numpy(), np.eye(4)[None].repeat(3, 0), atol=1e-12)
    torch.testing.assert_close(pose_matrix(aa, t, invert=True), invert_pose(T))


def test_pose_net_starts_small():
    torch.manual_seed(0)
    with torch.no_grad():
        aa, tr = PoseNet()(torch.rand(2, 6, 64, 96))
    assert aa.shape == tr.shape == (2, 3)
    assert float(aa.abs().max()) < 0.05 and float(tr.abs().max()) < 0.05
