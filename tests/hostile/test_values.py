"""Hostile numbers (issue 25, part C2): NaN and infinity in odometry, vehicle data, checkpoint weights,
options and config keys; integers over Python's 4300-digit limit; a resume shorter than the run; a
negative seed; numba without a writable cache. Each case: exit 2, one ``error:`` line naming the file or
option and the cause, the input unchanged, nothing new on disk."""

from __future__ import annotations

import json
import math
import re
import subprocess
import sys
import typing
from dataclasses import fields
from pathlib import Path

import pytest
import torch
import typer

from tests.disk import TEST_WIDTH
from urdn_cli.cameras import create
from urdn_cli.cli.main import app
from urdn_cli.nets import DepthNet
from urdn_cli.nets.checkpoint import Checkpoint
from urdn_cli.train import config as C

from .harness import Untouched, invoke, one_error_line
from .values_data import TRAIN, kitti_copy, woodscape_copy

HUGE = "1" * 5000  # over Python's 4300-digit int-string limit
CAM = create("kannala_brandt", width=64, height=32, fx=30.0, fy=30.0, cx=31.5, cy=15.5, k1=0.0, k2=0.0, k3=0.0,
             k4=0.0, name="kb64")


# ----- every float option of every command -----

def _float_options() -> set[tuple[str, str]]:
    """(command path, option) of every float-typed option of the CLI (``float`` or ``float | None``)."""
    found = set()

    def walk(cmd, path):
        if hasattr(cmd, "commands"):
            for name, sub in cmd.commands.items():
                walk(sub, [*path, name])
            return
        for p in cmd.params:
            ann = p.type_descriptor.annotation
            if ann is float or float in typing.get_args(ann):
                found.add((" ".join(path), p.opts[0]))

    walk(typer.main.get_command(app), [])
    return found


def _base(tmp: Path) -> dict[tuple[str, str], list[str]]:
    """A command line for each float option that reaches the option's check (the files need not exist:
    every check comes before any file is read)."""
    synth = ["synth", str(tmp / "out"), "--size", "64x32"]
    return {
        ("demo", "--minutes"): ["demo", str(tmp / "demo")],
        ("eval", "--min-depth"): ["eval", "--data", str(tmp), "--predictions", str(tmp / "p.npy")],
        ("eval", "--max-depth"): ["eval", "--data", str(tmp), "--predictions", str(tmp / "p.npy")],
        ("predict", "--warn-px"): ["predict", str(tmp / "a.png"), "--checkpoint", str(tmp / "m.pt"),
                                   "--out", str(tmp / "pred")],
        ("predict", "--fps"): ["predict", str(tmp / "a.png"), "--checkpoint", str(tmp / "m.pt"), "--out",
                               str(tmp / "pred"), "--video", str(tmp / "v.mp4")],
        ("calib convert", "--max-angle"): ["calib", "convert", str(tmp / "c.yaml"), "--to", "ucm"],
        **{("synth", o): synth for o in ("--fps", "--lidar-step", "--speed-noise", "--speed-bias", "--stamp-noise",
                                          "--focal-spread")},
    }


def test_the_float_option_table_covers_every_float_option(tmp_path):
    assert _float_options() == set(_base(tmp_path))


@pytest.mark.parametrize("value", ["nan", "inf", "-inf", "1e308"])
def test_every_float_option_refuses_non_finite_and_huge_values(tmp_path, monkeypatch, value):
    monkeypatch.chdir(tmp_path)
    for (cmd, opt), base in sorted(_base(tmp_path).items()):
        with Untouched(tmp_path) as u:
            r = invoke(*base, opt, value)
        line = one_error_line(r, opt)
        assert "must be" in line, (cmd, opt, line)  # the message says what the option takes
        u.assert_unchanged()


@pytest.mark.parametrize("minutes", ["nan", "inf", "1e308", "0", "-3", "20000"])
def test_demo_minutes_out_of_range_before_anything_starts(tmp_path, minutes):
    with Untouched(tmp_path) as u:
        r = invoke("demo", str(tmp_path / "demo"), "--minutes", minutes)
    line = one_error_line(r, "--minutes")
    assert "10080" in line or "finite" in line
    assert r.stderr.startswith("error: ")  # no blank line from the progress display before it
    u.assert_unchanged()


@pytest.mark.parametrize("args", [["synth", "OUT", "--size", "64x32", "--seed", "-1"], ["demo", "OUT", "--seed", "-1"],
                                  ["synth", "OUT", "--size", "64x32", "--seed", str(2**32)],
                                  ["train", "--data", "OUT", "--set", f"run.seed={2**32}"]])
def test_negative_or_huge_seed_is_one_line(tmp_path, monkeypatch, args):
    monkeypatch.chdir(tmp_path)
    args = [str(tmp_path / "out") if a == "OUT" else a for a in args]
    with Untouched(tmp_path) as u:
        r = invoke(*args)
    one_error_line(r, "seed", "0..4294967295")
    u.assert_unchanged()


# ----- every float key of the training config -----

def _float_keys() -> list[str]:
    return [f"{s}.{f.name}" for s, cls in C.SECTIONS.items()
            for f in fields(getattr(C.TrainConfig(), s)) if f.type == "float"]


def test_float_keys_are_found():
    keys = _float_keys()
    assert "optim.lr" in keys and "model.max_depth" in keys and "data.min_speed" in keys and len(keys) >= 14


@pytest.mark.parametrize("value", ["nan", "inf", "-inf", "1e308"])
def test_every_float_config_key_refuses_non_finite_and_huge_values(tmp_path, monkeypatch, value):
    monkeypatch.chdir(tmp_path)
    for key in _float_keys():
        with Untouched(tmp_path) as u:
            r = invoke("train", "--data", str(tmp_path / "d"), "--run-dir", str(tmp_path / "r"),
                       "--set", f"{key}={value}")
        one_error_line(r, "--set", key)
        u.assert_unchanged()


@pytest.mark.parametrize("where", ["config", "urdn.toml"])
def test_nan_in_a_config_file_or_the_workspace_is_one_line(tmp_path, monkeypatch, where):
    monkeypatch.chdir(tmp_path)
    if where == "config":
        (tmp_path / "c.toml").write_text("[optim]\nlr = nan\n")
        extra = ["--config", str(tmp_path / "c.toml")]
    else:
        (tmp_path / "urdn.toml").write_text("[train.model]\nmax_depth = inf\n")
        extra = []
    with Untouched(tmp_path) as u:
        r = invoke("train", "--data", str(tmp_path / "d"), "--run-dir", str(tmp_path / "r"), *extra)
    one_error_line(r, "c.toml" if where == "config" else "urdn.toml", "optim.lr" if where == "config" else "max_depth")
    u.assert_unchanged()


# ----- odometry and vehicle data -----

def _set_vf(data: Path, text: str) -> int:
    n = 0
    for f in sorted(data.glob("*/*_sync/oxts/data/*.txt")):
        v = f.read_text().split()
        v[8] = text  # vf, the forward speed (field 9 of 30)
        f.write_text(" ".join(v) + "\n")
        n += 1
    return n


@pytest.mark.parametrize("vf", ["nan", "1e999", "-inf", "2e3"])
def test_oxts_speed_that_is_not_finite_or_no_vehicles_is_refused(tmp_path, tmp_path_factory, monkeypatch, vf):
    data = kitti_copy(tmp_path_factory, tmp_path / "d")
    assert _set_vf(data, vf) >= 9  # every record of every drive
    monkeypatch.chdir(tmp_path)
    with Untouched(tmp_path) as u:
        r = invoke("train", "--data", str(data), "--run-dir", str(tmp_path / "r"), *TRAIN)
    line = one_error_line(r, "oxts/data/", ".txt", "vf")
    assert ("not a finite number" in line) if vf != "2e3" else ("over 1000 m/s" in line)
    u.assert_unchanged()


@pytest.mark.parametrize("speed", ["NaN", "Infinity", "-1e999", "1e5"])
def test_woodscape_ego_speed_that_is_not_finite_is_refused(tmp_path, tmp_path_factory, monkeypatch, speed):
    data = woodscape_copy(tmp_path_factory, tmp_path / "d")
    files = sorted((data / "vehicle_data").rglob("*.json"))
    assert len(files) >= 9
    for f in files:
        d = json.loads(f.read_text())
        f.write_text(json.dumps(d).replace(json.dumps(d["ego_speed"]), speed))
    monkeypatch.chdir(tmp_path)
    with Untouched(tmp_path) as u:
        r = invoke("train", "--data", str(data), "--run-dir", str(tmp_path / "r"), *TRAIN)
    line = one_error_line(r, "vehicle_data", ".json", "ego_speed")
    assert ("not a finite number" in line) if speed != "1e5" else ("3600 km/h" in line)
    u.assert_unchanged()


# ----- checkpoint weights -----

def _checkpoint(path: Path, poison: float | None) -> Path:
    torch.manual_seed(0)
    net = DepthNet(18, "distance", (0.1, 80.0), width=TEST_WIDTH)  # narrow (tests/disk.py): 1 MB, not 70 MB
    sd = net.state_dict()
    if poison is not None:
        key = [k for k, v in sd.items() if v.is_floating_point()][-1]  # one number of the last layer
        sd[key].view(-1)[0] = poison
    return Checkpoint(config={"run": {"preset": "tiny"}}, camera=CAM.to_dict(), size=(64, 32), output="distance",
                      depth_range=(0.1, 80.0), arch={"encoder_layers": 18, "super_resolution": True,
                                                     "scales": [0, 1, 2, 3], "pose_layers": 18, "width": TEST_WIDTH},
                      models={"depth": sd}, camera_sha256=CAM.geometry_sha256()).save(path)


@pytest.mark.slow  # writes and reads a ResNet-18 checkpoint twice: 4 s
@pytest.mark.parametrize("poison", [math.nan, math.inf])
def test_checkpoint_with_non_finite_weights_is_refused_by_predict_and_export(tmp_path, poison):
    import cv2
    import numpy as np

    ck = _checkpoint(tmp_path / "m.pt", poison)
    cv2.imwrite(str(tmp_path / "a.png"), np.full((32, 64, 3), 90, np.uint8))
    for args in (["predict", str(tmp_path / "a.png"), "--checkpoint", str(ck), "--out", str(tmp_path / "pred")],
                 ["export", str(ck), "--format", "torchscript", "--out", str(tmp_path / "m.ts.pt")]):
        with Untouched(tmp_path) as u:
            r = invoke(*args)
        one_error_line(r, "m.pt", "NaN or infinity")
        u.assert_unchanged()  # no --out folder, no 70 MB TorchScript left behind


@pytest.mark.slow  # a ResNet-18 checkpoint and the dataset: 3 s
def test_checkpoint_with_non_finite_weights_is_refused_by_eval(tmp_path, tmp_path_factory):
    data = kitti_copy(tmp_path_factory, tmp_path / "d")
    ck = _checkpoint(tmp_path / "m.pt", math.nan)
    with Untouched(tmp_path) as u:
        r = invoke("eval", "--data", str(data), "--checkpoint", str(ck), "--no-cache")
    one_error_line(r, "m.pt", "NaN or infinity")
    u.assert_unchanged()


@pytest.mark.full_width  # pretrained ResNet weights fit the full width only (tests/disk.py)
def test_pretrained_weights_with_nan_are_refused_before_training(tmp_path, tmp_path_factory, monkeypatch):
    from urdn_cli.nets.encoder import ResnetEncoder

    data = kitti_copy(tmp_path_factory, tmp_path / "d")
    sd = ResnetEncoder(18, 1).state_dict()  # torchvision's names
    sd["conv1.weight"][0, 0, 0, 0] = math.nan
    torch.save(sd, tmp_path / "r18.pth")
    monkeypatch.chdir(tmp_path)
    with Untouched(tmp_path) as u:
        r = invoke("train", "--data", str(data), "--run-dir", str(tmp_path / "r"), *TRAIN,
                   "--set", f'model.pretrained="{tmp_path / "r18.pth"}"')
    one_error_line(r, "r18.pth", "NaN or infinity", "conv1.weight")
    u.assert_unchanged()


# ----- integers over 4300 digits -----

def test_huge_integer_in_set_config_and_workspace_is_one_line(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    train = ["train", "--data", str(tmp_path / "d"), "--run-dir", str(tmp_path / "r")]
    (tmp_path / "c.toml").write_text(f"[optim]\nmax_steps = {HUGE}\n")
    with Untouched(tmp_path) as u:
        r = invoke(*train, "--set", f"optim.max_steps={HUGE}")
        line = one_error_line(r, "--set optim.max_steps", "more than 4300 digits")
        assert len(line) < 200  # the number is not echoed back
        r = invoke(*train, "--config", str(tmp_path / "c.toml"))
        one_error_line(r, "c.toml", "more than 4300 digits")
    u.assert_unchanged()
    (tmp_path / "urdn.toml").write_text(f"[synth]\nframes = {HUGE}\n")
    with Untouched(tmp_path) as u:
        for args in (train, ["synth", str(tmp_path / "out")], ["init", "--data", str(tmp_path)]):
            r = invoke(*args)
            one_error_line(r, "urdn.toml", "more than 4300 digits")
    u.assert_unchanged()


@pytest.mark.parametrize("name, text", [
    ("c.yaml", f"%YAML:1.0\n---\nimage_width: {HUGE}\nimage_height: 32\n"),
    ("c.json", '{"intrinsic": {"width": ' + HUGE + '}}'),
    ("c.xml", f'<?xml version="1.0"?>\n<opencv_storage>\n<image_width>{HUGE}</image_width>\n</opencv_storage>\n'),
], ids=["opencv-yaml", "woodscape-json", "opencv-xml"])
def test_huge_integer_in_yaml_or_json_calibration_is_one_line(tmp_path, name, text):
    (tmp_path / name).write_text(text)
    with Untouched(tmp_path) as u:
        r = invoke("calib", "show", str(tmp_path / name))
    one_error_line(r, name, "more than 4300 digits")
    u.assert_unchanged()


def test_huge_integer_in_vehicle_data_is_one_line(tmp_path, tmp_path_factory, monkeypatch):
    data = woodscape_copy(tmp_path_factory, tmp_path / "d")
    for f in (data / "vehicle_data").rglob("*.json"):
        f.write_text('{"timestamp": ' + HUGE + ', "ego_speed": 3.0}')
    monkeypatch.chdir(tmp_path)
    with Untouched(tmp_path) as u:
        r = invoke("train", "--data", str(data), "--run-dir", str(tmp_path / "r"), *TRAIN)
    one_error_line(r, "vehicle_data", ".json", "more than 4300 digits")
    u.assert_unchanged()


# ----- numba without a cache place -----

@pytest.mark.slow  # a child process imports torch and numba and compiles a kernel: 6 s
def test_numba_without_a_writable_cache_place_compiles_quietly(tmp_path):
    """With no cache locator (what numba finds for a read-only package and HOME) the kernels still load
    and compute: no traceback, nothing on stderr."""
    pytest.importorskip("numba")
    code = ("from numba.core import caching\n"
            "caching.CacheImpl._locator_classes = []\n"  # every place numba would cache in is refused
            "import numpy as np\n"
            "from urdn_cli.data.synthetic import kernels as K\n"
            "assert K.AVAILABLE\n"
            "print(float(K._rem(np.float32(-5.5), np.float32(2.0))))\n")
    root = Path(__file__).resolve().parents[2]
    p = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120, cwd=tmp_path,
                       env={"PATH": "/usr/bin:/bin", "HOME": str(tmp_path / "nohome"), "PYTHONPATH": str(root),
                            "PYTHONDONTWRITEBYTECODE": "1"})
    assert p.returncode == 0, p.stderr[-2000:]
    assert p.stdout.strip() == "0.5" and p.stderr == ""
    assert list(tmp_path.iterdir()) == []


# ----- resume shorter than the run -----

@pytest.mark.slow  # trains two steps: 27 s of CPU, 2 min of wall time at load 11 on the 2-core machine
def test_resume_with_fewer_steps_than_trained_is_one_line(tmp_path, tmp_path_factory, monkeypatch):
    data = kitti_copy(tmp_path_factory, tmp_path / "d")
    monkeypatch.chdir(tmp_path)
    run = ["train", "--data", str(data), "--run-dir", str(tmp_path / "r"), "--preset", "tiny",
           "--set", "data.size=64x32", "--set", "optim.batch_size=1", "--set", "run.validate=false",
           "--set", "data.workers=0", "--quiet"]
    r = invoke(*run, "--set", "optim.max_steps=2")
    assert r.exit_code == 0, r.stderr
    with Untouched(tmp_path) as u:
        r = invoke(*run, "--set", "optim.max_steps=1", "--resume")
    line = one_error_line(r, "last.pt", "--resume", "trained 2 steps", "optim.max_steps of at least 2")
    assert "Tried to step" not in line and re.search(r"optim.max_steps = 1\b", line)
    u.assert_unchanged()


@pytest.mark.parametrize("key, value, flag", [("speed_noise", '"x"', "--speed-noise"), ("frames", '"x"', "--frames"),
                                              ("fps", "nan", "--fps"), ("lidar_step", "inf", "--lidar-step")])
def test_synth_values_from_the_workspace_are_checked_as_flags_are(tmp_path, monkeypatch, key, value, flag):
    monkeypatch.chdir(tmp_path)
    (tmp_path / "urdn.toml").write_text(f"[synth]\n{key} = {value}\n")
    with Untouched(tmp_path) as u:
        r = invoke("synth", str(tmp_path / "out"), "--size", "64x32")
    one_error_line(r, flag, "must be")
    u.assert_unchanged()
