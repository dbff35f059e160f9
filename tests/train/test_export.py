"""``urdn export``: TorchScript and ONNX round trips against the PyTorch network, metadata, bad input."""

from __future__ import annotations

import json

import pytest
import torch
from typer.testing import CliRunner

from tests.disk import TEST_WIDTH
from urdn_cli.cameras import create
from urdn_cli.cli.main import app
from urdn_cli.nets import DepthNet, load_predictor
from urdn_cli.nets import export as E
from urdn_cli.nets.checkpoint import SCHEMA_VERSION, Checkpoint

CAM = create("kannala_brandt", width=96, height=64, fx=40.0, fy=40.0, cx=47.5, cy=31.5, k1=0.02, k2=-0.01,
             k3=0.0, k4=0.0, name="kb96")


@pytest.fixture(scope="module")
def model_pt(tmp_path_factory):
    """A light checkpoint (model.pt) of a ResNet-18 depth network with weights off their start."""
    torch.manual_seed(0)
    net = DepthNet(18, "distance", (0.1, 80.0), width=TEST_WIDTH)  # narrow (tests/disk.py): export is width-blind
    with torch.no_grad():
        for p in net.decoder.parameters():
            p.add_(0.05 * torch.randn_like(p))  # a depth map that varies over the image
    ck = Checkpoint(config={"run": {"preset": "tiny"}}, camera=CAM.to_dict(), size=(96, 64), output="distance",
                    depth_range=(0.1, 80.0),
                    arch={"encoder_layers": 18, "super_resolution": True, "scales": [0, 1, 2, 3], "pose_layers": 18,
                          "width": TEST_WIDTH},
                    models={"depth": net.state_dict()}, camera_sha256=CAM.geometry_sha256(), step=7)
    return ck.save(tmp_path_factory.mktemp("export") / "model.pt")


def _images(n=2):
    return torch.rand(n, 3, 64, 96, generator=torch.Generator().manual_seed(3))


def _reference(model_pt, x):
    return load_predictor(model_pt)(x)


@pytest.mark.slow  # traces a ResNet-18: 2.0 s CPU, 4.6 s wall on the busy 2-core machine (load 8)
def test_torchscript_round_trip(model_pt, tmp_path):
    out = tmp_path / "depth.ts.pt"
    r = CliRunner().invoke(app, ["export", str(model_pt), "--format", "torchscript", "--out", str(out), "--json"])
    assert r.exit_code == 0, r.stderr
    report = json.loads(r.stdout)
    assert report["check"]["max_relative_difference"] < 1e-5
    x = _images(3)  # another batch size than the trace's
    got, ref = E.run_exported(out, x), _reference(model_pt, x)
    assert got.shape == (3, 1, 64, 96)
    assert float(ref.std()) > 0.01  # the check compares a depth map, not a constant
    torch.testing.assert_close(got, ref, rtol=1e-5, atol=1e-5)
    meta = E.read_metadata(out)
    assert meta["camera"] == CAM.to_dict() and meta["size"] == [96, 64] and meta["output"] == "distance"
    assert meta["depth_range"] == [0.1, 80.0] and meta["format"] == "urdn-export" and meta["step"] == 7
    assert not [p.name for p in tmp_path.iterdir() if p.name.startswith(".")]  # no temporary left


@pytest.mark.slow  # traces a ResNet-18: 3.2 s CPU, 8.0 s wall on the busy 2-core machine (load 8)
def test_onnx_round_trip(model_pt, tmp_path):
    onnx = pytest.importorskip("onnx")
    pytest.importorskip("onnxruntime")
    out = tmp_path / "depth.onnx"
    r = CliRunner().invoke(app, ["export", str(model_pt), "--format", "onnx", "--out", str(out)])
    assert r.exit_code == 0, r.stderr
    assert "matches the checkpoint" in r.stdout
    onnx.checker.check_model(onnx.load(str(out)))
    x = _images(2)
    got, ref = E.run_exported(out, x), _reference(model_pt, x)
    assert got.shape == (2, 1, 64, 96)
    torch.testing.assert_close(got, ref, rtol=1e-3, atol=1e-4)  # onnxruntime kernels round differently
    meta = E.read_metadata(out)
    assert meta["camera"] == CAM.to_dict() and meta["size"] == [96, 64]
    props = {p.key: p.value for p in onnx.load(str(out)).metadata_props}
    assert props["size"] == "96x64" and props["camera_model"] == "kannala_brandt"


def test_format_not_installed_or_unknown_is_one_line(model_pt, tmp_path, monkeypatch):
    out = tmp_path / "depth.onnx"
    monkeypatch.setattr(E, "_importable", lambda name: False)
    r = CliRunner().invoke(app, ["export", str(model_pt), "--format", "onnx", "--out", str(out)])
    assert r.exit_code == 2 and len(r.stderr.strip().splitlines()) == 1
    assert "pip install 'urdn[onnx]'" in r.stderr and not out.exists()
    r = CliRunner().invoke(app, ["export", str(model_pt), "--format", "tflite", "--out", str(out)])
    assert r.exit_code == 2 and "--format must be one of torchscript, onnx" in r.stderr


def test_checkpoint_from_a_newer_urdn_is_one_line(model_pt, tmp_path):
    d = torch.load(model_pt, weights_only=True)
    d["schema_version"] = SCHEMA_VERSION + 1
    newer = tmp_path / "newer.pt"
    torch.save(d, newer)
    out = tmp_path / "depth.pt"
    r = CliRunner().invoke(app, ["export", str(newer), "--format", "torchscript", "--out", str(out)])
    assert r.exit_code == 2 and len(r.stderr.strip().splitlines()) == 1
    assert "newer.pt" in r.stderr and "newer than this urdn reads" in r.stderr and not out.exists()
    junk = tmp_path / "junk.pt"
    junk.write_bytes(b"PK\x03\x04 not really")
    r = CliRunner().invoke(app, ["export", str(junk), "--format", "torchscript", "--out", str(out)])
    assert r.exit_code == 2 and "junk.pt" in r.stderr and not out.exists()
