"""Checkpoints (``urdn_cli.nets.checkpoint``): plain data only, read with ``weights_only=True``; a pickle
payload runs nowhere (predict, eval, train --resume) and creates no file; ``model.pt``; resume checks
before it writes and knows a run by its camera's content; an interrupted epoch file is rewritten.
Only the schema test trains (slow); the others read the trainer's checkpoint of untrained networks."""

from __future__ import annotations

import builtins
import json
import random
import re
from pathlib import Path

import numpy as np
import pytest
import torch
from typer.testing import CliRunner

from tests.analytic import SceneDataset
from tests.disk import TEST_WIDTH
from urdn_cli.cameras import Camera, create
from urdn_cli.cli.main import app
from urdn_cli.errors import UserError
from urdn_cli.nets import DepthNet, load_predictor
from urdn_cli.nets.checkpoint import (
    SCHEMA_VERSION,
    Checkpoint,
    check_plain,
    load_checkpoint,
    rng_state,
    set_rng_state,
)
from urdn_cli.train.config import build
from urdn_cli.train.trainer import Trainer
from urdn_cli.train.training_data import TrainData

ROOT = Path(__file__).resolve().parents[2]


def _cam(source=None) -> Camera:
    cam = create("rectilinear", width=64, height=32, fx=36.0, fy=36.0, cx=31.5, cy=15.5, name="rect64")
    return Camera.from_dict({**cam.to_dict(), **({"source": source} if source else {})})


def _cfg(tmp_path, *extra):
    return build("tiny", sets=["batch_size=2", "max_steps=4", "epochs=3", "checkpoint_every=100", "log_every=1",
                               "sample_every=1000", "validate=false", f'luts="{tmp_path / "luts"}"', *extra])


def _train(tmp_path, run, cam=None, resume=False, stop_after=None, *extra):
    cam = cam or _cam()
    data = TrainData(SceneDataset(cam, n=6, seed=1), cam)
    return Trainer(_cfg(tmp_path, *extra), run, data, resume=resume).run(stop_after=stop_after)


class Payload:
    """Unpickling this creates ``marker``: the code-execution a weights_only load must refuse."""

    def __init__(self, marker: Path):
        self.marker = str(marker)

    def __reduce__(self):
        return (builtins.open, (self.marker, "w"))


@pytest.fixture(scope="module")
def trained(tmp_path_factory):
    """A finished 4-step run (epoch 1 of 3 steps, then 1 step): last.pt, model.pt, epoch_001.pt."""
    tmp = tmp_path_factory.mktemp("ck")
    _train(tmp, tmp / "run")
    return tmp / "run"


@pytest.fixture(scope="module")
def run(tmp_path_factory):
    """The files of a 4-step run without its training (a second, not ten): the trainer's own
    ``Checkpoint`` (``Trainer._checkpoint``) of its untrained networks, optimiser, schedule and RNG at
    the run's end (step 4, epoch 1, batch 1), written as the trainer writes them: last.pt, model.pt,
    epoch_001.pt."""
    tmp = tmp_path_factory.mktemp("ck")
    cam = _cam()
    tr = Trainer(_cfg(tmp), tmp / "run", TrainData(SceneDataset(cam, n=6, seed=1), cam))
    loop = tr._setup(None)
    loop.loader.close()
    loop.step, loop.epoch, loop.batch = 4, 1, 1
    ck = tr._checkpoint(loop)
    tr._save(ck, "last.pt")
    tr._save_epoch(ck, 1)
    return tmp / "run"


def _poisoned(src: Path, dst: Path, marker: Path) -> Path:
    d = torch.load(src, map_location="cpu", weights_only=True)
    d["note"] = Payload(marker)
    dst.parent.mkdir(parents=True, exist_ok=True)
    torch.save(d, dst)
    return dst


# ---------------------------------------------------------------- schema
@pytest.mark.slow
def test_trainer_writes_plain_checkpoints_and_model_pt(trained):
    ck_dir = trained / "checkpoints"
    assert sorted(p.name for p in ck_dir.iterdir()) == ["epoch_001.pt", "last.pt", "model.pt"]
    last, model = load_checkpoint(ck_dir / "last.pt"), load_checkpoint(ck_dir / "model.pt")
    for ck in (last, model, load_checkpoint(ck_dir / "epoch_001.pt")):
        assert ck.schema_version == SCHEMA_VERSION
        check_plain(ck.to_dict())
        assert ck.size == (64, 32) and ck.camera_sha256 == _cam().geometry_sha256()
    assert last.resumable and last.step == 4 and set(last.models) == {"depth", "pose"}
    assert not model.resumable and model.optimizer is None and set(model.models) == {"depth"}
    assert model.step == 4 and model.arch == last.arch and model.config == last.config
    assert last.arch["width"] == TEST_WIDTH and last.depth_net().encoder.num_ch_enc[-1] == 512 * TEST_WIDTH
    assert (ck_dir / "model.pt").stat().st_size < 0.2 * (ck_dir / "last.pt").stat().st_size
    x = torch.rand(1, 3, 32, 64)
    assert torch.equal(load_predictor(ck_dir / "model.pt")(x), load_predictor(ck_dir / "last.pt")(x))


def test_rng_state_is_plain_and_restores_every_generator():
    state = rng_state()
    check_plain(state)
    draws = (torch.rand(3), np.random.rand(3), random.random())  # noqa: NPY002
    set_rng_state(state)
    again = (torch.rand(3), np.random.rand(3), random.random())  # noqa: NPY002
    assert torch.equal(draws[0], again[0]) and np.array_equal(draws[1], again[1]) and draws[2] == again[2]
    with pytest.raises(ValueError, match="malformed rng state"):
        set_rng_state({"torch": torch.get_rng_state()})


def test_no_unsafe_load_anywhere_in_the_package():
    """Every torch.load in urdn_cli passes weights_only=True (and none passes False)."""
    for path in (ROOT / "urdn_cli").rglob("*.py"):
        text = path.read_text()
        assert "weights_only=" + "False" not in text, path
        for m in re.finditer(r"torch\.load\(([^)]*)\)", text):
            assert "weights_only=True" in m.group(1), (path, m.group(0))


@pytest.mark.parametrize("change, needle", [
    (lambda d: d.update(schema_version=SCHEMA_VERSION + 1), f"schema version {SCHEMA_VERSION + 1} is newer"),
    (lambda d: d.update(format="other/1"), "format 'other/1'"),
    (lambda d: d["arch"].update(encoder_layers=101), "unknown architecture: encoder_layers = 101"),
    (lambda d: d.update(size=[100000, 100000]), "outside 1..16384 px a side"),
    (lambda d: d.update(depth_range=[5.0, 1.0]), "depth_range"),
    (lambda d: d.update(output="disparity"), "output must be one of"),
    (lambda d: d.pop("models"), "missing 'models'"),
    (lambda d: d["models"].update(depth={"w": 1}), "models.depth is not a state dict"),
])
def test_malformed_checkpoints_are_one_line(run, tmp_path, change, needle):
    d = torch.load(run / "checkpoints" / "model.pt", weights_only=True)
    change(d)
    bad = tmp_path / "bad.pt"
    torch.save(d, bad)
    with pytest.raises(UserError, match=re.escape(needle)):
        load_checkpoint(bad)
    import cv2

    cv2.imwrite(str(tmp_path / "a.png"), np.zeros((32, 64, 3), np.uint8))
    r = CliRunner().invoke(app, ["predict", "--checkpoint", str(bad), str(tmp_path / "a.png"),
                                 "--out", str(tmp_path / "out")])
    assert r.exit_code == 2 and r.stderr.strip().splitlines() == [f"error: {e_line(bad)}"]
    assert needle in r.stderr and not (tmp_path / "out").exists()


def e_line(path):
    """The one-line message load_checkpoint gives for ``path``."""
    try:
        load_checkpoint(path)
    except UserError as e:
        return str(e)
    raise AssertionError("loaded")


def test_non_plain_data_is_refused(tmp_path):
    # a schema-1 last.pt kept numpy's RNG state as an ndarray: a Python object, refused like any other
    torch.save({"format": "urdn-checkpoint/1", "rng": {"numpy": np.zeros(3)}}, tmp_path / "np.pt")
    with pytest.raises(UserError, match=r"refused: it holds a Python object \(numpy"):
        load_checkpoint(tmp_path / "np.pt")


def test_legacy_plain_checkpoint_still_predicts(tmp_path):
    net = DepthNet(18, output="depth", depth_range=(0.1, 100.0))
    torch.save({"format": "urdn-checkpoint/1", "config": {}, "camera": _cam().to_dict(), "size": [64, 32],
                "output": "depth", "depth_range": [0.1, 100.0], "arch": {"encoder_layers": 18},
                "models": {"depth": net.state_dict()}}, tmp_path / "v1.pt")
    ck = load_checkpoint(tmp_path / "v1.pt")
    assert ck.schema_version == 1 and not ck.resumable
    assert load_predictor(tmp_path / "v1.pt")(torch.rand(1, 3, 32, 64)).shape == (1, 1, 32, 64)


def test_weights_that_do_not_fit_are_one_short_line(run, tmp_path):
    d = torch.load(run / "checkpoints" / "model.pt", weights_only=True)
    d["models"]["depth"] = {k: v for k, v in list(d["models"]["depth"].items())[:-40]}
    torch.save(d, tmp_path / "cut.pt")
    with pytest.raises(UserError, match=r"the depth weights do not fit the architecture: \d+ missing \(e\.g\. \S+\)$"):
        load_predictor(tmp_path / "cut.pt")


# ---------------------------------------------------------------- a pickle payload runs nowhere
def test_payload_checkpoint_is_refused_by_predict_and_creates_nothing(run, tmp_path):
    marker = tmp_path / "PWNED"
    bad = _poisoned(run / "checkpoints" / "model.pt", tmp_path / "bad.pt", marker)
    image = tmp_path / "a.png"
    import cv2

    cv2.imwrite(str(image), np.zeros((32, 64, 3), np.uint8))
    r = CliRunner().invoke(app, ["predict", "--checkpoint", str(bad), str(image), "--out", str(tmp_path / "pred")])
    assert r.exit_code == 2, r.stderr
    assert "refused: it holds a Python object (builtins.open" in r.stderr or "io.open" in r.stderr
    assert not marker.exists() and not (tmp_path / "pred").exists()


def test_payload_checkpoint_is_refused_by_eval_and_creates_nothing(run, tmp_path):
    from tests.evaluate import kitti_fixture as K

    root = tmp_path / "kitti"
    rng = np.random.default_rng(0)
    K.write_layout(root, [K.street_scan(rng, beams=16, azimuths=90) for _ in range(2)], images=True)
    before = sorted(str(p) for p in tmp_path.rglob("*"))
    marker = tmp_path / "PWNED"
    bad = _poisoned(run / "checkpoints" / "model.pt", tmp_path / "bad.pt", marker)
    r = CliRunner().invoke(app, ["eval", "--data", str(root), "--checkpoint", str(bad), "--no-cache"])
    assert r.exit_code == 2 and "refused" in r.stderr and len(r.stderr.strip().splitlines()) == 1, r.stderr
    assert not marker.exists()
    assert sorted(str(p) for p in tmp_path.rglob("*")) == sorted([*before, str(bad)])
    # the small model.pt is all eval needs
    r = CliRunner().invoke(app, ["eval", "--data", str(root), "--checkpoint", str(run / "checkpoints" / "model.pt"),
                                 "--no-cache", "--json"])
    assert r.exit_code == 0, r.stderr
    assert json.loads(r.stdout)["n_images"] == 2


def test_payload_checkpoint_is_refused_by_resume_and_creates_nothing(run, tmp_path):
    marker = tmp_path / "PWNED"
    target = tmp_path / "run2"
    _poisoned(run / "checkpoints" / "last.pt", target / "checkpoints" / "last.pt", marker)
    with pytest.raises(UserError, match="refused"):
        _train(tmp_path, target, resume=True)
    assert not marker.exists()
    assert sorted(p.name for p in target.rglob("*")) == ["checkpoints", "last.pt"]


# ---------------------------------------------------------------- resume
def _stamps(run: Path) -> dict:
    return {p: (p.stat().st_size, p.stat().st_mtime_ns) for p in run.rglob("*") if p.is_file()}


@pytest.mark.slow
def test_resume_by_camera_content_and_the_lost_epoch_checkpoint(tmp_path):
    run = tmp_path / "run"
    # 3 steps = the end of epoch 1: last.pt at (epoch 1, batch 0) and epoch_001.pt
    _train(tmp_path, run, _cam({"file": "data/calib.yaml"}), False, 3)
    epoch1 = run / "checkpoints" / "epoch_001.pt"
    kept = load_checkpoint(epoch1)
    epoch1.unlink()  # as if the kill came while it was being written
    # the same calibration read through another spelling of its path: the same run
    out = _train(tmp_path, run, _cam({"file": str(tmp_path / "x" / ".." / "data" / "calib.yaml")}), True)
    assert out["steps"] == 4 and epoch1.is_file()  # rewritten on resume
    again = load_checkpoint(epoch1)
    assert again.step == kept.step == 3
    for k, v in kept.models["depth"].items():
        assert torch.equal(v, again.models["depth"][k]), k


def test_resume_checks_before_it_writes(run, tmp_path):
    before = _stamps(run)
    other = create("rectilinear", width=64, height=32, fx=40.0, fy=40.0, cx=31.5, cy=15.5, name="rect64")
    with pytest.raises(UserError, match="belongs to another camera or size"):
        _train(tmp_path, run, other, True)
    with pytest.raises(UserError, match=r"the run was trained with scales \[0, 1, 2, 3\] \(now \[0, 1\]\)"):
        _train(tmp_path, run, None, True, None, "loss.num_scales=2")
    with pytest.raises(UserError, match="trained with encoder_layers 18 \\(now 34\\)"):
        _train(tmp_path, run, None, True, None, "model.encoder_layers=34")
    with pytest.raises(UserError, match=rf"trained with width {TEST_WIDTH} \(now 1\.0\)"):
        _train(tmp_path, run, None, True, None, "model.width=1")
    cfg = build("paper", sets=["batch_size=2", "max_steps=4", "epochs=3", "validate=false", 'pretrained=""',
                               "encoder_layers=18", "num_scales=4", f'luts="{tmp_path / "luts"}"'])
    data = TrainData(SceneDataset(_cam(), n=6, seed=1), _cam())
    with pytest.raises(UserError, match="preset 'tiny' \\(now 'paper'\\)"):
        Trainer(cfg, run, data, resume=True).run()
    assert _stamps(run) == before


@pytest.mark.parametrize("content", [b"", b"\x00" * 100, b"PK\x03\x04truncated"])
def test_resume_from_a_broken_last_pt_is_one_line(tmp_path, content):
    last = tmp_path / "run" / "checkpoints" / "last.pt"
    last.parent.mkdir(parents=True)
    last.write_bytes(content)
    with pytest.raises(UserError, match="cannot read checkpoint") as e:
        _train(tmp_path, tmp_path / "run", resume=True)
    assert "\n" not in str(e.value)
    assert not (tmp_path / "run" / "config.toml").exists()


def test_numpy_values_are_saved_as_plain_data(tmp_path):
    """A camera whose extrinsics hold numpy values is stored as numbers and tensors, not refused later."""
    from urdn_cli.nets.checkpoint import to_plain

    cam = {**_cam().to_dict(), "extrinsics": {"T_ref_from_cam": np.eye(4), "scale": np.float64(2.0)}}
    with pytest.raises(ValueError, match="is a (ndarray|float64), not plain data"):
        check_plain(cam)
    with pytest.raises(ValueError, match="scale is a float64, not plain data"):
        check_plain({"scale": np.float64(2.0)})
    plain = to_plain(cam)
    check_plain(plain)
    assert plain["extrinsics"]["scale"] == 2.0 and type(plain["extrinsics"]["scale"]) is float
    ck = Checkpoint(config={}, camera=cam, size=(64, 32), output="depth", depth_range=(0.1, 100.0),
                    arch={"encoder_layers": 18}, models={"depth": {"w": torch.zeros(2)}})
    back = load_checkpoint(ck.save(tmp_path / "c.pt"))
    assert torch.equal(back.camera["extrinsics"]["T_ref_from_cam"], torch.eye(4, dtype=torch.float64))
