"""``urdn export`` of a camera-conditioned checkpoint: the camera maps as a second graph input (any
camera: the round trip on a lens the checkpoint never saw matches eager inference to 1e-5 relative) or
baked for one named camera; a camera-blind checkpoint takes neither (one line, exit 2, nothing written)."""

from __future__ import annotations

import json

import pytest
import torch
from typer.testing import CliRunner

from tests.evaluate.camera_checkpoint import make_camera_checkpoint
from urdn_cli.cli.main import app
from urdn_cli.data.synthetic.lens_zoo import draw_lenses
from urdn_cli.nets import export as E
from urdn_cli.nets import load_predictor
from urdn_cli.nets.camera_maps import CHANNELS
from urdn_cli.nets.deploy import ServedCameras, batch_maps

pytestmark = pytest.mark.slow  # ResNet-18 checkpoints and traces (~2-5 s each)
SIZE = (64, 32)


@pytest.fixture(scope="module")
def setup(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("export_maps")
    lenses = {x.family: x.camera for x in draw_lenses(6, (64, 48), seed=0)}
    return {"tmp": tmp, "lenses": lenses,
            "rays": make_camera_checkpoint(tmp / "rays.pt", lenses["polynomial"], SIZE, "rays"),
            "blind": make_camera_checkpoint(tmp / "blind.pt", lenses["polynomial"], SIZE, "none")}


def _export(*args):
    return CliRunner().invoke(app, ["export", *map(str, args)])


def _rel(a, b):
    return float(((a - b).abs() / b.abs().clamp(min=1e-6)).max())


def test_pack_and_unpack_are_inverse():
    maps = [torch.rand(2, 5, 32 >> s, 64 >> s, generator=torch.Generator().manual_seed(s)) for s in range(4)]
    packed = E.pack_maps(maps)
    assert packed.shape == (2, 5, sum((32 >> s) * (64 >> s) for s in range(4)))
    assert torch.equal(packed[1, 2, 64 * 3 + 5], maps[0][1, 2, 3, 5])  # scale 0 first, row-major
    assert all(torch.equal(a, b) for a, b in zip(E.unpack_maps(packed, E.map_sizes(SIZE, 4)), maps, strict=True))


def test_a_graph_with_camera_input_matches_eager_inference_on_an_unseen_camera(setup, tmp_path):
    out = tmp_path / "rays.ts"
    r = _export(setup["rays"], "--format", "torchscript", "--out", out, "--camera-maps", "input", "--json")
    assert r.exit_code == 0, r.stderr
    rep = json.loads(r.stdout)
    assert rep["check"]["max_relative_difference"] < 1e-5
    meta = E.read_metadata(out)
    assert meta["camera_maps"] == "input"
    t = meta["camera_input_tensor"]
    assert t["name"] == "camera_maps" and t["channels"] == list(CHANNELS)
    assert t["scales"] == [[64, 32], [32, 16], [16, 8], [8, 4]] and t["shape"][2] == 2048 + 512 + 128 + 32
    pred = load_predictor(setup["rays"])
    served = ServedCameras(pred, tmp_path / "luts")
    ds, eucm = setup["lenses"]["double_sphere"], setup["lenses"]["eucm"]
    x = torch.rand(3, 3, 32, 64, generator=torch.Generator().manual_seed(5))  # not the trace's batch
    # one unseen camera for every image (maps of batch 1)
    want = pred(x, served.maps(ds))
    got = E.run_exported(out, x, E.pack_maps(served.maps(ds)))
    assert got.shape == (3, 1, 32, 64) and _rel(got, want) < 1e-5
    assert _rel(pred(x), want) > 1e-3  # the camera input changes the output: the graph really reads it
    # a camera per image
    per = [served.maps(ds), served.maps(eucm), served.maps(ds)]
    want = pred(x, batch_maps(per))
    assert _rel(E.run_exported(out, x, E.pack_maps(batch_maps(per))), want) < 1e-5


def test_baked_maps_of_a_named_camera_are_that_cameras_prediction(setup, tmp_path):
    lens = setup["lenses"]["double_sphere"]
    calib = tmp_path / "ds.yaml"
    calib.write_text(lens.to_yaml())
    out = tmp_path / "ds.ts"
    r = _export(setup["rays"], "--format", "torchscript", "--out", out, "--camera-maps", "baked", "--calib", calib,
                "--luts", tmp_path / "luts", "--json")
    assert r.exit_code == 0, r.stderr
    assert json.loads(r.stdout)["check"]["max_relative_difference"] < 1e-5
    meta = E.read_metadata(out)
    assert meta["camera_maps"] == "baked" and meta["camera"]["model"] == "double_sphere"
    assert meta["camera"]["width"] == 64 and meta["checkpoint_camera"]["model"] == "polynomial"
    pred = load_predictor(setup["rays"])
    x = torch.rand(2, 3, 32, 64, generator=torch.Generator().manual_seed(6))
    want = pred(x, ServedCameras(pred, tmp_path / "luts").maps(lens))
    assert _rel(E.run_exported(out, x), want) < 1e-5 and _rel(pred(x), want) > 1e-3
    # the default: the checkpoint's own camera baked in
    own = tmp_path / "own.ts"
    assert _export(setup["rays"], "--format", "torchscript", "--out", own).exit_code == 0
    assert E.read_metadata(own)["camera_maps"] == "baked" and _rel(E.run_exported(own, x), pred(x)) < 1e-5


@pytest.mark.parametrize("args, problem", [
    (["--camera-maps", "input"], "a camera-blind checkpoint (camera_input = none) takes no camera maps"),
    (["--camera-maps", "both"], "--camera-maps must be one of input, baked"),
])
def test_bad_camera_maps_options_are_one_line_and_write_nothing(setup, tmp_path, args, problem):
    r = _export(setup["blind"], "--format", "torchscript", "--out", tmp_path / "o.ts", *args)
    lines = r.stderr.strip().splitlines()
    assert r.exit_code == 2 and len(lines) == 1 and problem in lines[0] and "Traceback" not in r.stderr
    assert not any(tmp_path.iterdir())


def test_the_onnx_graph_with_camera_input_matches_eager_inference(setup, tmp_path):
    onnx = pytest.importorskip("onnx")  # urdn[onnx]; not installed in every environment
    pytest.importorskip("onnxruntime")
    out = tmp_path / "rays.onnx"
    r = _export(setup["rays"], "--format", "onnx", "--out", out, "--camera-maps", "input")
    assert r.exit_code == 0, r.stderr
    model = onnx.load(str(out))
    onnx.checker.check_model(model)
    assert [i.name for i in model.graph.input] == ["images", "camera_maps"]
    pred = load_predictor(setup["rays"])
    ds = setup["lenses"]["double_sphere"]
    maps = ServedCameras(pred, tmp_path / "luts").maps(ds)
    x = torch.rand(3, 3, 32, 64, generator=torch.Generator().manual_seed(7))
    assert _rel(E.run_exported(out, x, E.pack_maps(maps)), pred(x, maps)) < 1e-5  # measured 1.1e-6 (onnxruntime 1.32)
