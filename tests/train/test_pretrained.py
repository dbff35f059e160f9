"""ImageNet-format encoder weights: torchvision files (hub cache or path), timm .safetensors, the pose
encoder's 6-channel first layer, the presets, and one-line errors for bad files.

The weights files are written here from a plain ResNet defined in this file (torchvision's module
names, no torchvision import, no download), so the test knows every tensor the file holds. Marked
``full_width``: the tiny preset as it ships (the tests' narrow networks take no pretrained weights).
"""

from __future__ import annotations

import subprocess
import sys

import pytest
import torch
from torch import nn

from urdn_cli.errors import UserError
from urdn_cli.nets import DepthNet, PoseNet, ResnetEncoder, load_pretrained
from urdn_cli.nets.encoder import imagenet_path, pretrained_sources, resnet_depth

pytestmark = pytest.mark.full_width  # ImageNet's ResNets fit the full-width network only (tests/disk.py)


class _Basic(nn.Module):
    def __init__(self, cin, c, stride):
        super().__init__()
        self.conv1, self.bn1 = nn.Conv2d(cin, c, 3, stride, 1, bias=False), nn.BatchNorm2d(c)
        self.conv2, self.bn2 = nn.Conv2d(c, c, 3, 1, 1, bias=False), nn.BatchNorm2d(c)
        if stride != 1 or cin != c:
            self.downsample = nn.Sequential(nn.Conv2d(cin, c, 1, stride, bias=False), nn.BatchNorm2d(c))


class _Bottle(nn.Module):
    def __init__(self, cin, c, stride):
        super().__init__()
        self.conv1, self.bn1 = nn.Conv2d(cin, c, 1, bias=False), nn.BatchNorm2d(c)
        self.conv2, self.bn2 = nn.Conv2d(c, c, 3, stride, 1, bias=False), nn.BatchNorm2d(c)
        self.conv3, self.bn3 = nn.Conv2d(c, 4 * c, 1, bias=False), nn.BatchNorm2d(4 * c)
        if stride != 1 or cin != 4 * c:
            self.downsample = nn.Sequential(nn.Conv2d(cin, 4 * c, 1, stride, bias=False), nn.BatchNorm2d(4 * c))


def plain_resnet_state_dict(depth: int, seed: int = 0, batches_tracked: bool = False, width: int = 64) -> dict:
    """The state dict of a torchvision-layout ResNet-``depth`` with random weights and statistics,
    ``fc`` included; without ``num_batches_tracked`` (as torchvision's files) unless asked. ``width``: the first
    stage's channels (64 as torchvision's; fewer: a small file of the same keys and block layout)."""
    torch.manual_seed(seed)
    counts = {18: (2, 2, 2, 2), 34: (3, 4, 6, 3), 50: (3, 4, 6, 3)}[depth]
    block, e = (_Bottle, 4) if depth == 50 else (_Basic, 1)
    net = nn.Module()
    net.conv1, net.bn1 = nn.Conv2d(3, width, 7, 2, 3, bias=False), nn.BatchNorm2d(width)
    cin = width
    for i, (n, c) in enumerate(zip(counts, (width, 2 * width, 4 * width, 8 * width), strict=True), 1):
        blocks = []
        for j in range(n):
            blocks.append(block(cin, c, 2 if (j == 0 and i > 1) else 1))
            cin = c * e
        setattr(net, f"layer{i}", nn.Sequential(*blocks))
    net.fc = nn.Linear(8 * width * e, 1000)
    sd = net.state_dict()
    for k, v in sd.items():  # non-trivial statistics, so a load that skipped them would show
        if k.endswith("running_mean"):
            v.normal_()
        elif k.endswith("running_var"):
            v.uniform_(0.5, 2.0)
        elif k.endswith("bn1.weight") or k.endswith("bn2.weight"):
            v.uniform_(0.5, 1.5)
    if not batches_tracked:
        sd = {k: v for k, v in sd.items() if not k.endswith("num_batches_tracked")}
    return sd


@pytest.fixture
def hub(tmp_path, monkeypatch):
    """An empty torch hub folder (torch.hub.get_dir() points at it)."""
    d = tmp_path / "hub"
    (d / "checkpoints").mkdir(parents=True)
    old = torch.hub.get_dir()
    torch.hub.set_dir(str(d))
    yield d
    torch.hub.set_dir(old)


def _save(sd, path):
    torch.save(sd, path)
    return path


@pytest.mark.parametrize("depth", [18, 34, 50])
def test_torchvision_file_without_num_batches_tracked_loads_exactly(tmp_path, depth):
    # a file of 8-channel stages into an encoder of width 8/64 (the full ResNet-50 file is 100 MB): the same keys,
    # block layout and load; full-width files start the networks in test_presets_start_from_imagenet_weights
    sd = plain_resnet_state_dict(depth, seed=depth, width=8)
    assert not any(k.endswith("num_batches_tracked") for k in sd)
    path = _save(sd, tmp_path / f"resnet{depth}.pth")
    enc = load_pretrained(ResnetEncoder(depth, width=8 / 64), path)
    own = enc.state_dict()
    for k, v in sd.items():
        if not k.startswith("fc."):
            assert torch.equal(own[k], v), k
    assert resnet_depth(sd) == depth


def test_pose_encoder_first_layer_is_repeated_and_halved(tmp_path):
    sd = plain_resnet_state_dict(18, seed=3)
    path = _save(sd, tmp_path / "r18.pth")
    pose = PoseNet(18)
    load_pretrained(pose.encoder, path)
    w = sd["conv1.weight"]
    assert pose.encoder.conv1.weight.shape == (64, 6, 7, 7)
    torch.testing.assert_close(pose.encoder.conv1.weight[:, :3], w / 2, rtol=0, atol=0)
    torch.testing.assert_close(pose.encoder.conv1.weight[:, 3:], w / 2, rtol=0, atol=0)
    # a frame pair of two equal images gives the single-image response of the file's first layer
    x = torch.rand(1, 3, 32, 32)
    torch.testing.assert_close(
        torch.nn.functional.conv2d(torch.cat([x, x], 1), pose.encoder.conv1.weight, stride=2, padding=3),
        torch.nn.functional.conv2d(x, w, stride=2, padding=3),
        rtol=1e-5,
        atol=1e-5,
    )
    assert torch.equal(pose.encoder.layer4[1].conv2.weight, sd["layer4.1.conv2.weight"])


def test_imagenet_from_the_hub_cache_and_the_missing_message(hub):
    with pytest.raises(UserError) as e:
        imagenet_path(34)
    msg = str(e.value)
    assert "\n" not in msg
    assert "https://download.pytorch.org/models/resnet34-b627a593.pth" in msg
    assert str(hub / "checkpoints" / "resnet34-b627a593.pth") in msg
    sd = plain_resnet_state_dict(34, seed=1, width=8)  # 8-channel stages: 1 MB, not 87 MB
    _save(sd, hub / "checkpoints" / "resnet34-b627a593.pth")
    enc = load_pretrained(ResnetEncoder(34, width=8 / 64), "imagenet")
    assert torch.equal(enc.conv1.weight, sd["conv1.weight"])
    assert torch.equal(enc.layer3[5].bn2.running_var, sd["layer3.5.bn2.running_var"])


def test_timm_safetensors(tmp_path):
    st = pytest.importorskip("safetensors.torch")
    sd = plain_resnet_state_dict(18, seed=5, batches_tracked=True)
    path = tmp_path / "model.safetensors"
    st.save_file({k: v.contiguous() for k, v in sd.items()}, str(path))
    enc = load_pretrained(ResnetEncoder(18), path)
    assert torch.equal(enc.conv1.weight, sd["conv1.weight"])
    assert torch.equal(enc.layer2[0].downsample[1].running_mean, sd["layer2.0.downsample.1.running_mean"])
    path.write_bytes(path.read_bytes()[:5000])  # truncated
    with pytest.raises(UserError, match="model.safetensors: cannot read pretrained weights"):
        load_pretrained(ResnetEncoder(18), path)


def test_safetensors_without_the_package_says_what_to_install(tmp_path, monkeypatch):
    path = tmp_path / "model.safetensors"
    path.write_bytes(b"\0" * 16)
    monkeypatch.setitem(sys.modules, "safetensors.torch", None)  # import fails
    monkeypatch.setitem(sys.modules, "safetensors", None)
    with pytest.raises(UserError, match="pip install safetensors"):
        load_pretrained(ResnetEncoder(18), path)


@pytest.mark.slow  # ResNet-18/34/50 weights files: 2.2 s CPU, 5.8 s wall on the busy 2-core machine
def test_bad_weights_files_are_one_line_errors(tmp_path):
    # files of 8-channel stages (their keys and block layouts are ResNets'; a full ResNet-50 file is 100 MB)
    p34 = _save(plain_resnet_state_dict(34, width=8), tmp_path / "resnet34.pth")
    with pytest.raises(UserError, match=r"resnet34.pth: these are ResNet-34 weights, but the encoder is a ResNet-18"):
        load_pretrained(ResnetEncoder(18), p34)
    p50 = _save(plain_resnet_state_dict(50, width=8), tmp_path / "resnet50.pth")
    with pytest.raises(UserError, match="ResNet-50 weights, but the encoder is a ResNet-34"):
        load_pretrained(ResnetEncoder(34), p50)
    whole = _save(plain_resnet_state_dict(18, width=8), tmp_path / "whole.pth").read_bytes()
    (tmp_path / "cut.pth").write_bytes(whole[: len(whole) // 2])
    with pytest.raises(UserError, match="cut.pth: cannot read pretrained weights") as e:
        load_pretrained(ResnetEncoder(18), tmp_path / "cut.pth")
    assert "\n" not in str(e.value)
    (tmp_path / "junk.pth").write_text("not a state dict")
    with pytest.raises(UserError, match="junk.pth: cannot read"):
        load_pretrained(ResnetEncoder(18), tmp_path / "junk.pth")
    odd = {k: v for k, v in plain_resnet_state_dict(18, width=8).items() if k != "layer1.0.bn1.weight"}
    with pytest.raises(UserError, match="missing layer1.0.bn1.weight"):
        load_pretrained(ResnetEncoder(18), _save(odd, tmp_path / "odd.pth"))
    with pytest.raises(UserError, match="pretrained weights not found"):
        load_pretrained(ResnetEncoder(18), tmp_path / "absent.pth")


def test_pose_source_follows_the_depth_source():
    assert pretrained_sources("imagenet", "auto", 50) == ("imagenet", "imagenet")
    assert pretrained_sources("a.pth", "auto", 18) == ("a.pth", "a.pth")
    assert pretrained_sources("a34.pth", "auto", 34) == ("a34.pth", "")  # a ResNet-34 file cannot start a ResNet-18
    assert pretrained_sources("", "imagenet", 18) == ("", "imagenet")
    assert pretrained_sources("imagenet", "", 18) == ("imagenet", "")


def _trainer_models(tmp_path, preset_name, *sets):
    from tests.analytic import SceneDataset
    from urdn_cli.cameras import create
    from urdn_cli.train.config import build
    from urdn_cli.train.trainer import Trainer
    from urdn_cli.train.training_data import TrainData

    cam = create("rectilinear", width=64, height=32, fx=36.0, fy=36.0, cx=31.5, cy=15.5, name="rect64")
    cfg = build(preset_name, sets=["device=cpu", *sets])
    tr = Trainer(cfg, tmp_path / "run", TrainData(SceneDataset(cam, n=2, seed=1), cam))
    return cfg, tr._models()


@pytest.mark.parametrize("preset_name", ["tiny", "paper"])
def test_presets_start_from_imagenet_weights(tmp_path, hub, preset_name):
    sd18 = plain_resnet_state_dict(18, seed=7)
    _save(sd18, hub / "checkpoints" / "resnet18-f37072fd.pth")
    sets = ["model.pretrained=imagenet"] if preset_name == "tiny" else []
    cfg, (depth, pose) = _trainer_models(tmp_path, preset_name, *sets)
    assert cfg.model.pretrained == "imagenet"
    assert isinstance(depth, DepthNet)
    assert torch.equal(depth.encoder.conv1.weight, sd18["conv1.weight"])
    assert torch.equal(depth.encoder.layer4[1].bn2.running_mean, sd18["layer4.1.bn2.running_mean"])
    torch.testing.assert_close(pose.encoder.conv1.weight, torch.cat([sd18["conv1.weight"]] * 2, 1) / 2)


@pytest.mark.slow  # ResNet-18/34/50 weights files: 1.4 s CPU, 3.4 s wall on the busy 2-core machine
def test_resnet50_depth_and_resnet18_pose_start_independently(tmp_path, hub):
    sd18, sd50 = plain_resnet_state_dict(18, seed=8), plain_resnet_state_dict(50, seed=9)
    _save(sd18, hub / "checkpoints" / "resnet18-f37072fd.pth")
    _save(sd50, hub / "checkpoints" / "resnet50-0676ba61.pth")
    _, (depth, pose) = _trainer_models(tmp_path, "paper", "model.encoder_layers=50")
    assert torch.equal(depth.encoder.conv1.weight, sd50["conv1.weight"])
    assert torch.equal(depth.encoder.layer4[2].conv3.weight, sd50["layer4.2.conv3.weight"])
    torch.testing.assert_close(pose.encoder.conv1.weight, torch.cat([sd18["conv1.weight"]] * 2, 1) / 2)
    # the pose encoder from its own file, the depth encoder from scratch
    own = _save(plain_resnet_state_dict(18, seed=10), tmp_path / "pose18.pth")
    _, (depth2, pose2) = _trainer_models(tmp_path, "tiny", f'model.pose_pretrained="{own}"')
    assert torch.equal(pose2.encoder.layer1[0].conv1.weight, torch.load(own)["layer1.0.conv1.weight"])
    assert not torch.equal(depth2.encoder.conv1.weight, sd18["conv1.weight"])


@pytest.mark.slow
def test_paper_preset_without_imagenet_weights_is_one_line_exit_2(tmp_path):
    """``urdn train --preset paper`` with an empty torch hub cache: one line saying what to download
    and where, exit 2, before the run folder is written. A weights file of another architecture: the
    same."""
    import os

    from urdn_cli.data.synthetic.writer import SynthOptions, synthesize

    data = tmp_path / "kitti"
    synthesize(SynthOptions(out=data, camera="kitti", size=(174, 64), sequences=1, frames=5, seed=4,
                            lidar_azimuth_step=0.72))
    env = {**os.environ, "TORCH_HOME": str(tmp_path / "torch_home")}
    run_dir = tmp_path / "run"
    cmd = [sys.executable, "-m", "urdn_cli", "train", "--preset", "paper", "--data", str(data),
           "--run-dir", str(run_dir), "--quiet", "--set", "data.size=96x32"]
    r = subprocess.run(cmd, capture_output=True, text=True, timeout=120, env=env, cwd=tmp_path)
    assert r.returncode == 2, r.stderr
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and "Traceback" not in r.stderr
    expect = tmp_path / "torch_home" / "hub" / "checkpoints" / "resnet18-f37072fd.pth"
    assert "https://download.pytorch.org/models/resnet18-f37072fd.pth" in lines[0] and str(expect) in lines[0]
    assert not run_dir.exists()
    p34 = _save(plain_resnet_state_dict(34, width=8), tmp_path / "resnet34.pth")  # told by its blocks, not its size
    r = subprocess.run([*cmd, "--set", f'model.pretrained="{p34}"'], capture_output=True, text=True, timeout=120,
                       env=env, cwd=tmp_path)
    assert r.returncode == 2, r.stderr
    msg = f"error: {p34}: these are ResNet-34 weights, but the encoder is a ResNet-18"
    assert r.stderr.strip().splitlines() == [msg]
    assert not run_dir.exists()
