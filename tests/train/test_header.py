"""``urdn train``'s header (issue 28): the size and where it came from (preset, workspace, --config,
--set), the warnings (a workspace value over the preset's, a camera id that is not the data's), and the
header's lines as ``urdn train`` prints them before its first step."""

from __future__ import annotations

import cv2
import numpy as np
import pytest

from tests.hostile.harness import invoke
from urdn_cli.calib import write_camera
from urdn_cli.cameras import Camera
from urdn_cli.train.config import build, sources
from urdn_cli.train.header import aspect_warning, camera_warning, override_warnings, size_source

WS = "/ws/urdn.toml"
NATIVE = (1392, 512)


def test_size_from_the_preset():
    cfg = build("tiny")
    assert size_source(cfg, NATIVE, None) == "auto: preset tiny's size for a 1392x512 camera"
    assert override_warnings(cfg, None, NATIVE) == []


def test_size_from_the_workspace_warns_over_the_preset():
    cfg = build("tiny", {"_path": WS, "workspace": {"size": "608x224"}})
    assert cfg.data.size == "608x224" and size_source(cfg, NATIVE, WS) == f"workspace {WS}"
    assert sources(cfg)["data.size"] == [(WS, "608x224")]
    (w,) = override_warnings(cfg, WS, NATIVE)
    assert w == (f"{WS} sets data.size = 608x224, not preset tiny's size (192x64 for this camera); "
                 "--set data.size=auto gives the preset's")


def test_a_workspace_value_over_a_preset_value_warns():
    cfg = build("tiny", {"_path": WS, "train": {"optim": {"batch_size": 8}}})
    assert override_warnings(cfg, WS, NATIVE) == [f"{WS} sets optim.batch_size = 8 over preset tiny's 4"]
    # the same value as the preset's, or a key the preset does not set: nothing to say
    assert override_warnings(build("tiny", {"_path": WS, "train": {"optim": {"batch_size": 4}}}), WS, NATIVE) == []
    assert override_warnings(build("tiny", {"_path": WS, "train": {"model": {"min_depth": 0.2}}}), WS, NATIVE) == []


def test_size_from_a_config_file_and_from_set(tmp_path):
    f = tmp_path / "run.toml"
    f.write_text('[data]\nsize = "256x96"\n')
    cfg = build("tiny", {"_path": WS, "workspace": {"size": "608x224"}}, f)
    assert cfg.data.size == "256x96" and size_source(cfg, NATIVE, WS) == f"--config {f}"
    assert override_warnings(cfg, WS, NATIVE) == []  # the workspace's size is not the one trained
    cfg = build("tiny", {"_path": WS, "workspace": {"size": "608x224"}}, f, ["data.size=128x64"])
    assert cfg.data.size == "128x64" and size_source(cfg, NATIVE, WS) == "--set"
    cfg = build("paper", None, None, ["data.size=auto"])
    assert size_source(cfg, NATIVE, None) == "auto: preset paper's size for a 1392x512 camera"


def test_camera_id_that_is_not_the_datas():
    cfg = build("tiny", None, None, [], {"data": {"camera": "03"}})
    assert camera_warning(cfg, ["02"]) == ("data.camera = 03 but the training frames are camera 02: they are "
                                           "warped with camera 03's calibration (pass --camera 02, or leave it out)")
    assert camera_warning(build("tiny", None, None, [], {"data": {"camera": "2"}}), ["02"]) is None
    assert camera_warning(build("tiny"), ["02"]) is None


def test_a_size_of_another_aspect_warns_naming_both():
    assert aspect_warning((224, 608), NATIVE) == ("the training size 224x608 has aspect 0.37, the camera 1392x512 "
                                                  "2.72 (width first: WxH): the lens is stretched by 0.14")
    assert aspect_warning((512, 256), NATIVE) == ("the training size 512x256 has aspect 2.00, the camera 1392x512 "
                                                  "2.72: the lens is stretched by 0.74")
    assert aspect_warning((608, 224), NATIVE) is None and aspect_warning((640, 224), NATIVE) is None
    assert aspect_warning((608, 224), None) is None


@pytest.mark.slow  # one training step (its checkpoint is 0.5 GB): 10-60 s on the busy 2-core machine
def test_train_prints_the_header_before_the_first_step(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    data = tmp_path / "rec"
    (data / "images").mkdir(parents=True)
    rng = np.random.default_rng(1)
    for i in range(5):
        cv2.imwrite(str(data / "images" / f"{i:03d}.png"), rng.integers(0, 255, (32, 64, 3), dtype=np.uint8))
    write_camera(Camera("rectilinear", dict(fx=50.0, fy=50.0, cx=31.5, cy=15.5), 64, 32, name="phone"),
                 data / "calib.yaml")
    (tmp_path / "urdn.toml").write_text('[workspace]\nsize = "64x32"\n')
    r = invoke("train", "--preset", "tiny", "--data", data, "--run-dir", tmp_path / "run", "--set",
               "optim.batch_size=2", "--set", "optim.max_steps=1", "--set", "data.workers=0", "--set",
               "run.validate=false", "--json")
    assert r.exit_code == 0, r.stderr
    err = [" ".join(ln.split()) for ln in r.stderr.splitlines()]
    ws = tmp_path / "urdn.toml"
    assert err[:2] == ["preset tiny", f"size 64x32 (workspace {ws})"]
    assert err[2].startswith("device cpu, ") and " threads, in-process loading" in err[2]
    assert err[3] == f"run {tmp_path / 'run'} (new)"
    assert err[4].startswith(f"ray table {tmp_path / 'luts' / 'auto'}/rectilinear-64x32-s1-") and err[4].endswith(
        ".h5 (baked now)")
    assert err[5] == f"data {data} (frames layout): 3 training samples, 3 validation, 1 calibration(s)"
    assert err[6].startswith("scale no odometry: scale-ambiguous")
    assert err[7].startswith("tensorboard o")
    assert err[8] == (f"warning: {ws} sets data.size = 64x32, not preset tiny's size (160x64 for this camera); "
                      "--set data.size=auto gives the preset's")
