"""Issue 14, safe by construction: atomic outputs with the user's umask, stale temporaries, one writer
at a time, bounded sizes, and one line (exit 2) for every bad input listed in the issue.

Checkpoints: tests/train/test_checkpoint.py. Fuzzing of every file kind: tests/test_fuzz_files.py.
Concurrent writers and SIGKILL: tests/test_concurrency.py.
"""

from __future__ import annotations

import json
import os
import re
import stat
import subprocess
import sys

import h5py
import numpy as np
import pytest
from typer.testing import CliRunner

from urdn_cli import lut
from urdn_cli.cli.main import app
from urdn_cli.errors import UserError
from urdn_cli.fsutil import atomic_path, remove_stale_in, write_text_atomic
from urdn_cli.limits import MAX_SIDE
from urdn_cli.locking import exclusive, lock_path

from .lut.fixtures import kitti02


def dead_pid() -> int:
    """The pid of a process that has exited (and been reaped)."""
    p = subprocess.Popen([sys.executable, "-c", "pass"])
    p.wait()
    return p.pid


def one_error_line(r, *needles: str) -> str:
    assert r.exit_code == 2, (r.exit_code, r.stdout, r.stderr)
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("error: "), r.stderr
    assert "Traceback" not in r.stderr
    for n in needles:
        assert n in lines[0], (n, lines[0])
    return lines[0]


# ---------------------------------------------------------------- atomic outputs
@pytest.mark.parametrize("umask, mode", [(0o022, 0o644), (0o077, 0o600), (0o002, 0o664)])
def test_atomic_outputs_get_the_users_umask(tmp_path, umask, mode):
    old = os.umask(umask)
    try:
        p = write_text_atomic(tmp_path / "a.txt", "x")
        t = lut.save(lut.bake(kitti02(), (16, 8), scales=1), tmp_path / "t.h5")
    finally:
        os.umask(old)
    assert stat.S_IMODE(p.stat().st_mode) == mode
    assert stat.S_IMODE(t.stat().st_mode) == mode


def test_temporary_names_carry_the_pid_and_stale_ones_are_removed(tmp_path):
    target = tmp_path / "a.txt"
    seen = []
    with atomic_path(target, suffix=".png") as tmp:
        seen.append(tmp.name)
        tmp.write_text("x")
    assert seen[0].startswith(f".a.txt.tmp-{os.getpid()}-") and seen[0].endswith(".png")
    dead = dead_pid()
    stale_file = tmp_path / f".a.txt.tmp-{dead}-0a1b2c3d.tmp"
    stale_dir = tmp_path / f".a.txt.partial-{dead}"
    live = tmp_path / f".a.txt.tmp-{os.getpid()}-ffffffff.tmp"  # a writer still at work: kept
    other = tmp_path / f".b.txt.tmp-{dead}-00000000.tmp"  # another target's: left to its own writer
    for p in (stale_file, live, other):
        p.write_text("partial")
    stale_dir.mkdir()
    (stale_dir / "f").write_text("x")
    write_text_atomic(target, "y")
    assert target.read_text() == "y"
    assert not stale_file.exists() and not stale_dir.exists()
    assert live.exists() and other.exists()
    assert remove_stale_in(tmp_path) == [other]
    assert live.exists()


def test_a_failed_write_names_the_users_path_and_leaves_nothing(tmp_path):
    target = tmp_path / "t.h5"
    with pytest.raises(OSError) as e, atomic_path(target) as tmp:
        raise OSError(28, f"Unable to create file (name = '{tmp}')")
    assert str(target) in str(e.value) and ".tmp-" not in str(e.value)
    assert list(tmp_path.iterdir()) == []


# ---------------------------------------------------------------- locks
def test_second_writer_of_a_table_exits_2_naming_the_holder(tmp_path):
    calib = tmp_path / "c.yaml"
    calib.write_text(kitti02().to_yaml())
    out = tmp_path / "t.h5"
    with exclusive(out, "table"):
        assert f"pid {os.getpid()}" in lock_path(out).read_text()
        r = CliRunner().invoke(app, ["lut", "bake", "--calib", str(calib), "--size", "32x16", "--scales", "1",
                                     "--out", str(out)])
    one_error_line(r, str(out), "another urdn process is writing this table", f"pid {os.getpid()}")
    assert not out.exists() and not lock_path(out).exists()
    r = CliRunner().invoke(app, ["lut", "bake", "--calib", str(calib), "--size", "32x16", "--scales", "1",
                                 "--out", str(out)])
    assert r.exit_code == 0, r.stderr
    assert sorted(p.name for p in tmp_path.iterdir()) == ["c.yaml", "t.h5"]


def test_a_lock_dies_with_its_holder(tmp_path):
    target = tmp_path / "run"
    code = ("import sys, time; from urdn_cli.locking import exclusive\n"
            f"with exclusive({str(target)!r}):\n    print('held', flush=True); time.sleep(60)\n")
    p = subprocess.Popen([sys.executable, "-c", code], stdout=subprocess.PIPE, text=True)
    try:
        assert p.stdout.readline().strip() == "held"
        with pytest.raises(UserError, match=f"pid {p.pid}"):
            with exclusive(target):
                pass
    finally:
        p.kill()
        p.wait()
    assert lock_path(target).exists()  # left by the killed holder, holding nothing
    with exclusive(target):
        pass
    assert not lock_path(target).exists()


def test_a_waiting_writer_gets_the_lock_when_the_holder_finishes(tmp_path):
    import threading

    target = tmp_path / "t.h5"
    order = []
    with exclusive(target):
        th = threading.Thread(target=lambda: (exclusive(target, wait=30).__enter__(), order.append("got")))
        th.start()
        th.join(0.5)
        assert order == []  # still waiting
    th.join(10)
    assert order == ["got"]


# ---------------------------------------------------------------- tables: never the user's overwritten
def _user_table(tmp_path, cam, size=(32, 16), scales=1):
    path = lut.default_path(cam, size, tmp_path)
    lut.save(lut.bake(cam, size, scales=scales), path)
    return path


def test_user_table_with_nan_rays_is_refused_not_rebaked(tmp_path):
    cam = kitti02()
    path = _user_table(tmp_path, cam)
    with h5py.File(path, "a") as f:
        rays = f["scale_0/rays"][()]
        rays[3, 4] = np.nan
        f["scale_0/rays"][...] = rays
    before = path.read_bytes()
    with pytest.raises(UserError, match=r"1 valid pixel\(s\) whose ray is not finite.*urdn lut bake .*--force"):
        lut.get_or_bake(cam, (32, 16), scales=1, folder=tmp_path)
    assert path.read_bytes() == before


@pytest.mark.parametrize("content", [b"", b"garbage" * 10, b"\x89HDF\r\n\x1a\n" + bytes(40)])
def test_unreadable_user_table_is_refused_and_kept(tmp_path, content):
    cam = kitti02()
    path = lut.default_path(cam, (32, 16), tmp_path)
    path.write_bytes(content)
    with pytest.raises(UserError) as e:
        lut.get_or_bake(cam, (32, 16), scales=1, folder=tmp_path)
    msg = str(e.value)
    assert msg.startswith(f"{path}: ") and "--force" in msg and "\n" not in msg
    assert path.read_bytes() == content


def test_trainings_own_table_is_rebaked_when_damaged(tmp_path):
    cam = kitti02()
    first = lut.get_or_bake(cam, (32, 16), scales=1, folder=tmp_path)
    first.path.write_bytes(b"damaged")
    again = lut.get_or_bake(cam, (32, 16), scales=1, folder=tmp_path)
    assert again.path == first.path
    np.testing.assert_array_equal(lut.load(first.path).rays(0), first.rays(0))


def test_bake_options(tmp_path, monkeypatch):
    calib = tmp_path / "c.yaml"
    calib.write_text(kitti02().to_yaml())
    base = ["lut", "bake", "--calib", str(calib), "--out", str(tmp_path / "t.h5")]
    one_error_line(CliRunner().invoke(app, [*base, "--size", "32x16", "--scales", "0"]), "--scales must be at least 1")
    one_error_line(CliRunner().invoke(app, [*base, "--size", "100000x100000"]), f"1..{MAX_SIDE} px a side")
    # a table over the pixel bound of what urdn reads back is never baked
    one_error_line(CliRunner().invoke(app, [*base, "--size", "8192x8192"]), "over the limit of 16777216 (4096x4096)")
    # the memory estimate is checked before anything is allocated
    monkeypatch.setattr("urdn_cli.limits.available_memory", lambda: 2**30)
    one_error_line(CliRunner().invoke(app, [*base, "--size", "4096x4096"]), "needs about 2.5 GiB", "1.0 GiB")
    assert list(tmp_path.iterdir()) == [calib]


# ---------------------------------------------------------------- training: options checked together
@pytest.mark.parametrize("sets, needle", [
    (["optim.max_steps=5"], "warm-up of exactly one step"),
    (["optim.pct_start=1"], "no annealing phase"),
    (["optim.lr=nan"], "optim.lr must be float"),
    (["optim.lr=inf"], "optim.lr must be float"),
    (["data.size=32768x64"], f"32768x64 is outside the limit of 1..{MAX_SIDE} px a side"),
    (["model.min_depth=true"], "model.min_depth must be float"),
    (["model.min_depth='0.1'"], "model.min_depth must be float"),
])
def test_train_option_checks(tmp_path, sets, needle):
    args = ["train", "--preset", "tiny", "--data", str(tmp_path), "--run-dir", str(tmp_path / "r")]
    for s in sets:
        args += ["--set", s]
    one_error_line(CliRunner().invoke(app, args), needle)
    assert not (tmp_path / "r").exists()


@pytest.mark.parametrize("args, needle", [
    (["--fps", "nan"], "--fps must be a finite number"),
    (["--lidar-step", "nan"], "--lidar-step must be a finite number"),
    (["--fps", "inf"], "--fps must be a finite number"),
    (["--size", "100000x100000"], f"1..{MAX_SIDE} px a side"),
])
def test_synth_numbers_and_sizes(tmp_path, args, needle):
    out = tmp_path / "o"
    one_error_line(CliRunner().invoke(app, ["synth", str(out), *args]), needle)
    assert list(tmp_path.iterdir()) == []


def test_schedule_problem_matches_torch():
    """Exactly the (steps, pct_start) pairs torch's OneCycleLR divides by zero on are refused."""
    import warnings

    import torch

    from urdn_cli.train.config import schedule_problem
    from urdn_cli.train.optim import one_cycle, ranger

    for total in (1, 2, 3, 4, 5, 10, 20):
        for pct in (0.0, 0.1, 0.2, 0.25, 0.3, 0.5, 0.9, 1.0):
            opt = ranger([torch.nn.Parameter(torch.zeros(1))])
            crashed = False
            try:
                sched = one_cycle(opt, 1e-3, total, pct, 25.0, 1e4)
                with warnings.catch_warnings():
                    warnings.simplefilter("ignore")
                    for _ in range(max(total, 2) - 1):
                        sched.step()
            except ZeroDivisionError:
                crashed = True
            assert (schedule_problem(total, pct) is not None) == (crashed or pct >= 1), (total, pct)


def test_synth_memory_estimate_is_checked_before_rendering(tmp_path, monkeypatch):
    monkeypatch.setattr("urdn_cli.limits.available_memory", lambda: 2**30)
    out = tmp_path / "o"
    one_error_line(CliRunner().invoke(app, ["synth", str(out), "--size", "2048x1024"]),
                   "rendering at 2048x1024 needs about 1.4 GiB", "1.0 GiB is available")
    assert list(tmp_path.iterdir()) == []


def test_synth_renders_fewer_frames_at_once_where_memory_is_short(tmp_path, monkeypatch):
    from urdn_cli.limits import synth_memory, synth_threads

    # 720 B/px per frame in flight: 1024x1024 is 0.70 GiB a thread
    assert synth_memory((1024, 1024), 3) == 3 * 720 * 1024 * 1024
    monkeypatch.setattr("urdn_cli.limits.available_memory", lambda: int(2.5 * 2**30))
    assert synth_threads((1024, 1024), 8) == 3
    assert synth_threads((1024, 1024), 2) == 2
    assert synth_threads((4096, 4096), 8) == 1  # one frame does not fit either: check_memory says so
    # two frames fit: 22.5 MiB of pixels and a 39 MiB LiDAR sweep (256000 rays at 0.09 deg) each
    monkeypatch.setattr("urdn_cli.limits.available_memory", lambda: 130 * 2**20)
    r = CliRunner().invoke(app, ["synth", str(tmp_path / "o"), "--size", "256x128", "--frames", "3",
                                 "--sequences", "1", "--threads", "4", "--json"])
    assert r.exit_code == 0, r.output
    assert json.loads(r.stdout)["threads"] == 2


# ---------------------------------------------------------------- eval: honest output
@pytest.fixture(scope="module")
def kitti_eval(tmp_path_factory):
    from .evaluate import kitti_fixture as K

    root = tmp_path_factory.mktemp("kitti")
    rng = np.random.default_rng(3)
    lines = K.write_layout(root, [K.street_scan(rng, beams=32, azimuths=400) for _ in range(2)])
    return root, lines


def test_clamped_predictions_are_counted_in_a_warning(kitti_eval, tmp_path):
    root, lines = kitti_eval
    depth = np.full((2, 375, 1242), 10.0, np.float32)
    depth[0, :, :600] = 0.0  # zero and negative depths: clamped to --min-depth by the protocol
    depth[1, :100] = -3.0
    np.save(tmp_path / "d.npy", depth)
    r = CliRunner().invoke(app, ["eval", "--data", str(root), "--predictions", str(tmp_path / "d.npy"),
                                 "--no-cache", "--camera", "rectified"])
    assert r.exit_code == 0, r.stderr
    warn = [ln for ln in r.stderr.splitlines() if "clamped" in ln]
    assert len(warn) == 1 and "were below --min-depth 0.001 m" in warn[0]
    n, of = (int(x) for x in warn[0].split("warning: ")[1].split(" predicted")[0].split(" of "))
    assert 0 < n < of
    depth[:] = 0.0
    np.save(tmp_path / "z.npy", depth)
    r = CliRunner().invoke(app, ["eval", "--data", str(root), "--predictions", str(tmp_path / "z.npy"),
                                 "--no-cache", "--camera", "rectified", "--median-scaling"])
    one_error_line(r, "median predicted depth at the ground-truth pixels is 0", "median scaling is undefined")


def test_truncated_eval_cache_is_rebuilt(kitti_eval, tmp_path):
    root, lines = kitti_eval
    np.save(tmp_path / "d.npy", np.full((2, 375, 1242), 10.0, np.float32))
    args = ["eval", "--data", str(root), "--predictions", str(tmp_path / "d.npy"), "--camera", "rectified",
            "--cache-dir", str(tmp_path / "cache"), "--json"]
    first = CliRunner().invoke(app, args)
    assert first.exit_code == 0, first.stderr
    (cached,) = (tmp_path / "cache").glob("*.npz")
    cached.write_bytes(cached.read_bytes()[:200])
    import json

    for _ in range(2):  # the damaged cache is a miss, rewritten whole: the next eval reads it again
        r = CliRunner().invoke(app, args)
        assert r.exit_code == 0, r.stderr
        assert json.loads(r.stdout)["metrics"] == json.loads(first.stdout)["metrics"]
    assert json.loads(r.stdout)["ground_truth"]["from_cache"] is True


def test_synth_refuses_a_calibration_claiming_a_huge_size(tmp_path):
    text = kitti02().to_yaml()  # a Camera of that size cannot exist: the file is edited
    (tmp_path / "big.yaml").write_text(re.sub(r"(?m)^(width|height): \d+$", r"\1: 100000", text))
    r = CliRunner().invoke(app, ["synth", str(tmp_path / "o"), "--camera", str(tmp_path / "big.yaml")])
    one_error_line(r, "is outside the limit of 1..16384 px a side")
    assert not (tmp_path / "o").exists()


@pytest.mark.parametrize("content", [b"\x80K" + bytes(range(200)), b"\x80\x02" + b"garbage" * 30, b"PK\x03\x04" * 20],
                         ids=["protocol-75", "protocol-2", "zip-magic"])
def test_garbage_checkpoint_to_predict_is_exactly_one_line(tmp_path, content):
    """torch warns about odd pickle protocols in such files; the user sees only our one line."""
    import cv2

    cv2.imwrite(str(tmp_path / "x.png"), np.zeros((32, 64, 3), np.uint8))
    (tmp_path / "bad.pt").write_bytes(content)
    r = CliRunner().invoke(app, ["predict", "--checkpoint", str(tmp_path / "bad.pt"), str(tmp_path / "x.png"),
                                 "--out", str(tmp_path / "out")])
    one_error_line(r, str(tmp_path / "bad.pt"))
    assert not (tmp_path / "out").exists()


def test_lock_file_of_a_folder_given_as_dot_or_with_a_slash(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    assert lock_path(".") == tmp_path.parent / f".{tmp_path.name}.lock"
    assert lock_path("runs/tiny/") == tmp_path / "runs" / ".tiny.lock"
