"""``camera_input``: the camera-blind networks are today's, bit for bit; a rays network starts as the
blind one, takes its camera maps at the input and every output scale, and learns from them."""

from __future__ import annotations

import hashlib

import pytest
import torch

from tests.train.train_cameras import camera
from urdn_cli.lut import bake
from urdn_cli.nets import DepthNet, PoseNet
from urdn_cli.nets.camera_maps import NUM_CHANNELS, table_maps
from urdn_cli.nets.encoder import ResnetEncoder, load_pretrained

# digests and outputs of DepthNet(18, "depth", (0.1, 100), True, (0, 1, 2, 3), init_depth=10) and
# PoseNet(18), each built after torch.manual_seed(0), recorded at commit f2e60cd (before camera_input)
DEPTH_KEYS, DEPTH_WEIGHTS, DEPTH_N = "01d3de7292728107", "f82e06c7885b8ed2", 158
POSE_KEYS, POSE_WEIGHTS, POSE_N = "3d1a1555599470a9", "25ffb83063bb16e3", 128
# per scale: sum of ("metres", s), ("metres", s)[0, 0, 5, 7], sum of ("sigmoid", s) on image(2, 3, 32, 64)
DEPTH_OUT = [(43110.95994091034, 10.531368255615234, 34.86893093958497),
             (42707.730456352234, 10.686595916748047, 8.818543830420822),
             (49736.58727836609, 10.147130012512207, 1.8693138295784593),
             (56249.52904987335, 13.725768089294434, 0.40979412477463484)]
POSE_AA0 = [0.00027934956597164273, -3.742877015611157e-05, 4.797600195161067e-05]
POSE_T0 = [-0.0007924222154542804, 0.00066699757007882, 6.711661990266293e-05]


def digest(sd: dict) -> tuple[str, str]:
    keys, weights = hashlib.sha256(), hashlib.sha256()
    for name, v in sd.items():
        keys.update(f"{name}:{tuple(v.shape)}:{v.dtype};".encode())
        weights.update(v.contiguous().numpy().tobytes())
    return keys.hexdigest()[:16], weights.hexdigest()[:16]


def image(B: int, C: int, H: int, W: int) -> torch.Tensor:
    n = B * C * H * W
    return (torch.sin(torch.arange(n, dtype=torch.float32) * 0.37) * 0.5 + 0.5).view(B, C, H, W)


def depth_net(camera_input: str = "none", seed: int = 0) -> DepthNet:
    torch.manual_seed(seed)
    return DepthNet(18, "depth", (0.1, 100.0), True, (0, 1, 2, 3), init_depth=10.0, camera_input=camera_input)


def pose_net(camera_input: str = "none", seed: int = 0) -> PoseNet:
    torch.manual_seed(seed)
    return PoseNet(18, camera_input=camera_input)


@pytest.fixture(scope="module")
def fisheye_maps():
    """The camera maps of the 190° polynomial fisheye's table at 64x32, scales 0..3."""
    return table_maps(bake(camera("polynomial"), (64, 32), scales=4), 4)


def test_blind_networks_are_todays_bit_for_bit():
    """The default (``camera_input`` not given) and ``camera_input = "none"``: today's keys, shapes,
    weights (sha256 of their bytes) and outputs."""
    torch.manual_seed(0)
    d = DepthNet(18, "depth", (0.1, 100.0), True, (0, 1, 2, 3), init_depth=10.0).eval()
    torch.manual_seed(0)
    p = PoseNet(18).eval()
    assert digest(depth_net("none").state_dict()) == (DEPTH_KEYS, DEPTH_WEIGHTS)
    assert digest(pose_net("none").state_dict()) == (POSE_KEYS, POSE_WEIGHTS)
    assert digest(d.state_dict()) == (DEPTH_KEYS, DEPTH_WEIGHTS) and len(d.state_dict()) == DEPTH_N
    assert digest(p.state_dict()) == (POSE_KEYS, POSE_WEIGHTS) and len(p.state_dict()) == POSE_N
    with torch.no_grad():
        out = d(image(2, 3, 32, 64))
        for s, (total, pixel, sig) in enumerate(DEPTH_OUT):
            assert float(out[("metres", s)].double().sum()) == pytest.approx(total, rel=1e-6)
            assert float(out[("metres", s)][0, 0, 5, 7]) == pytest.approx(pixel, rel=1e-6)
            assert float(out[("sigmoid", s)].double().sum()) == pytest.approx(sig, rel=1e-6)
        aa, t = p(image(2, 6, 32, 64))
    assert aa[0].tolist() == pytest.approx(POSE_AA0, rel=1e-5, abs=1e-9)
    assert t[0].tolist() == pytest.approx(POSE_T0, rel=1e-5, abs=1e-9)
    with pytest.raises(ValueError, match="takes no camera maps"):
        d(image(1, 3, 32, 64), [torch.zeros(1, NUM_CHANNELS, 32, 64)])


@pytest.mark.slow
def test_rays_networks_start_as_the_blind_ones(fisheye_maps):
    blind, rays = depth_net().eval(), depth_net("rays").eval()
    sb, sr = blind.state_dict(), rays.state_dict()
    assert list(sb) == list(sr)  # the same keys in the same order; bound maps are never saved
    widened = {k for k in sb if sb[k].shape != sr[k].shape}
    assert widened == {"encoder.conv1.weight", *(f"decoder.upconv1.{4 - s}.conv.weight" for s in range(4))}
    for k in sb:
        if k in widened:  # the blind weights, then NUM_CHANNELS input channels of zeros
            assert sr[k].shape[1] == sb[k].shape[1] + NUM_CHANNELS
            assert torch.equal(sr[k][:, : sb[k].shape[1]], sb[k]) and not sr[k][:, sb[k].shape[1]:].any()
        else:
            assert torch.equal(sb[k], sr[k]), k
    x = image(2, 3, 32, 64)
    with torch.no_grad():
        ob, orays = blind(x), rays(x, fisheye_maps)
    for s in range(4):
        torch.testing.assert_close(orays[("metres", s)], ob[("metres", s)], rtol=1e-5, atol=0)
    pb, pr = pose_net().eval(), pose_net("rays").eval()
    assert tuple(pr.encoder.conv1.weight.shape) == (64, 6 + NUM_CHANNELS, 7, 7)
    pair = image(2, 6, 32, 64)
    with torch.no_grad():
        for a, b in zip(pb(pair), pr(pair, fisheye_maps), strict=True):
            torch.testing.assert_close(b, a, rtol=1e-5, atol=1e-9)


def test_rays_networks_learn_from_the_maps_and_see_them_at_every_scale(fisheye_maps):
    net = depth_net("rays")
    out = net(image(2, 3, 32, 64), fisheye_maps)
    sum(out[("metres", s)].mean() for s in range(4)).backward()
    # the zero-initialised camera weights get a gradient: training can start using the maps
    assert net.encoder.conv1.weight.grad[:, 3:].abs().sum() > 0
    for s in range(4):
        g = net.decoder.upconv1[4 - s].conv.weight.grad
        assert g[:, -NUM_CHANNELS:].abs().sum() > 0, f"scale {s}"
    # once those weights are not zero, the camera changes the output (the 64x32 pinhole vs the fisheye)
    with torch.no_grad():
        for p in (net.encoder.conv1.weight, *(net.decoder.upconv1[4 - s].conv.weight for s in range(4))):
            p[:, -NUM_CHANNELS:] = 0.05
    net.eval()
    pinhole = table_maps(bake(camera("rectilinear"), (64, 32), scales=4), 4)
    with torch.no_grad():
        a, b = net(image(1, 3, 32, 64), fisheye_maps), net(image(1, 3, 32, 64), pinhole)
    assert (a[("metres", 0)] - b[("metres", 0)]).abs().max() > 1e-3
    with pytest.raises(ValueError, match="needs camera maps"):
        net(image(1, 3, 32, 64))
    with pytest.raises(ValueError, match="camera maps of scale 1"):
        net(image(1, 3, 32, 64), [fisheye_maps[0], fisheye_maps[0], *fisheye_maps[2:]])


@pytest.mark.slow
def test_bound_maps_serve_any_batch_and_stacked_per_sample_maps_tile(fisheye_maps):
    net = depth_net("rays").eval()
    with torch.no_grad():
        p = next(net.parameters())
        net.decoder.upconv1[4].conv.weight[:, -NUM_CHANNELS:] = 0.1  # scale 0 uses the maps
        p.data[:, 3:] = 0.01
    net.bind_camera(fisheye_maps)
    assert set(net.state_dict()) == set(depth_net().state_dict())
    x = image(3, 3, 32, 64)
    pinhole = table_maps(bake(camera("rectilinear"), (64, 32), scales=4), 4)
    with torch.no_grad():
        bound = net(x)[("metres", 0)]
        explicit = net(x, fisheye_maps)[("metres", 0)]
        # 3 frames of 1 sample each with its own camera, maps of 1 sample for the stacked (3·1) batch
        mixed = net(x[:2], [torch.stack([f, q]) for f, q in zip(fisheye_maps, pinhole, strict=True)])[("metres", 0)]
        pin = net(x[1:2], pinhole)[("metres", 0)]
    torch.testing.assert_close(bound, explicit, rtol=0, atol=0)
    torch.testing.assert_close(mixed[0], explicit[0], rtol=1e-5, atol=1e-6)
    torch.testing.assert_close(mixed[1], pin[0], rtol=1e-5, atol=1e-6)
    with pytest.raises(ValueError, match="takes no camera maps"):
        depth_net().bind_camera(fisheye_maps)


def test_pretrained_weights_load_into_widened_first_convolutions(tmp_path):
    torch.manual_seed(1)
    src = ResnetEncoder(18)
    path = tmp_path / "resnet18.pth"
    torch.save({k: v for k, v in src.state_dict().items() if not k.endswith("num_batches_tracked")}, path)
    for n in (1, 2):
        enc = load_pretrained(ResnetEncoder(18, n, extra_channels=NUM_CHANNELS), path)
        w = enc.conv1.weight
        assert tuple(w.shape) == (64, 3 * n + NUM_CHANNELS, 7, 7)
        for i in range(n):  # Monodepth2's rule for n frames, then zeros for the camera maps
            torch.testing.assert_close(w[:, 3 * i:3 * i + 3], src.conv1.weight / n, rtol=0, atol=0)
        assert not w[:, 3 * n:].any()
        torch.testing.assert_close(enc.layer4[1].conv2.weight, src.layer4[1].conv2.weight, rtol=0, atol=0)


@pytest.mark.slow
def test_checkpoints_with_a_bad_or_mismatched_camera_input_are_one_line(tmp_path):
    from urdn_cli.errors import UserError
    from urdn_cli.nets import load_predictor
    from urdn_cli.nets.checkpoint import load_checkpoint

    cam = camera("rectilinear").scaled(64, 32)
    w = 0.125  # narrow networks (tests/disk.py): the files are 1 MB, not 70 MB
    blind = DepthNet(18, output="depth", depth_range=(0.1, 100.0), init_depth=None, width=w)

    def save(name: str, arch: dict, weights: dict) -> str:
        torch.save({"format": "urdn-checkpoint", "schema_version": 2, "config": {}, "camera": cam.to_dict(),
                    "size": [64, 32], "output": "depth", "depth_range": [0.1, 100.0],
                    "arch": {"encoder_layers": 18, "width": w, **arch}, "models": {"depth": weights}}, tmp_path / name)
        return tmp_path / name

    assert load_checkpoint(save("old.pt", {}, blind.state_dict())).arch["camera_input"] == "none"  # before the key
    with pytest.raises(UserError, match="arch.camera_input must be one of none, rays, got 'fisheye'$"):
        load_checkpoint(save("bad.pt", {"camera_input": "fisheye"}, blind.state_dict()))
    with pytest.raises(UserError, match=r"the depth weights do not fit the architecture: .*encoder\.conv1\.weight"):
        load_predictor(save("blind_as_rays.pt", {"camera_input": "rays"}, blind.state_dict()))
    # a rays checkpoint's network comes back with its camera's maps bound, from the camera alone
    rays = DepthNet(18, output="depth", depth_range=(0.1, 100.0), init_depth=None, camera_input="rays", width=w)
    pred = load_predictor(save("rays.pt", {"camera_input": "rays"}, rays.state_dict()))
    want = table_maps(bake(cam, (64, 32), scales=4), 4)
    assert all(torch.equal(getattr(pred.net.camera_slot, f"s{s}")[0], want[s]) for s in range(4))
    assert pred(image(2, 3, 32, 64)).shape == (2, 1, 32, 64)
