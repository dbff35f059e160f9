"""``model.init_depth``: where every output starts (the depth head's bias), checked and used."""

from __future__ import annotations

import pytest
import torch

from urdn_cli.nets.depth_net import DepthNet
from urdn_cli.train.config import ConfigError, build


@pytest.mark.parametrize("output, metres", [("distance", 2.0), ("depth", 2.0), ("depth", 10.0)])
def test_every_output_starts_near_init_depth(output, metres):
    torch.manual_seed(0)
    net = DepthNet(18, output, (0.1, 100.0), init_depth=metres).eval()
    with torch.no_grad():
        out = net(torch.rand(1, 3, 64, 96))
    d = out[("metres", 0)]
    # the bias alone puts the output at init_depth; the random weights move it by little
    assert float(d.median()) == pytest.approx(metres, rel=0.25)


def test_the_key_is_read_and_bounded():
    assert build("tiny", {}, None, []).model.init_depth == 10.0
    assert build("tiny", {}, None, ["model.init_depth=2.0"]).model.init_depth == 2.0
    with pytest.raises(ConfigError, match=r"model.init_depth \(200.0\) must lie between model.min_depth"):
        build("tiny", {}, None, ["model.init_depth=200.0"])
