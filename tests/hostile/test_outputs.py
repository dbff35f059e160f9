"""Issue 25, part B: never write over an input, one lock per run folder, nothing written on exit 2, and
write failures that name the user's path and the cause.

Each case builds its input in ``tmp_path``, runs ``urdn`` as a user would, and asserts exit 2, one stderr
line naming the file and the cause, the inputs unchanged and nothing new on disk (``harness``).
"""

from __future__ import annotations

import errno
import os
import resource
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from urdn_cli.calib import write_camera
from urdn_cli.cameras import create
from urdn_cli.cameras.catalogue import kitti_raw_camera
from urdn_cli.errors import UserError
from urdn_cli.fsutil import (
    atomic_path,
    file_key,
    new_folder,
    refuse_overwrite,
    same_file,
    temporary_name,
    write_failure,
    write_text_atomic,
)
from urdn_cli.locking import exclusive, lock_path

from .harness import Untouched, invoke, one_error_line

REPO = Path(__file__).resolve().parents[2]
NEVER = "never writes over an input"


def camera():
    return create("brown_conrady", width=1392, height=512, name="kitti_02", **dict(kitti_raw_camera().params))


@pytest.fixture
def calib(tmp_path) -> Path:
    path = tmp_path / "c.yaml"
    write_camera(camera(), path)
    return path


@pytest.fixture(scope="module")
def table_bytes(tmp_path_factory) -> bytes:
    from urdn_cli import lut

    path = tmp_path_factory.mktemp("table") / "t.h5"
    lut.save(lut.bake(camera(), (32, 16), 1), path)
    return path.read_bytes()


@pytest.fixture(scope="module")
def ckpt_bytes(tmp_path_factory) -> bytes:
    from tests.evaluate.checkpoint_fixture import make_checkpoint

    path = tmp_path_factory.mktemp("ckpt") / "m.pt"
    make_checkpoint(path, camera(), size=(64, 32))
    return path.read_bytes()


def spell(kind: str, target: Path, tmp_path: Path) -> Path:
    """Another name of the file ``target``: relative, absolute, with ``..``, a symlink or a hard link."""
    if kind == "same":
        return target
    if kind == "relative":
        return Path(os.path.relpath(target, Path.cwd()))
    if kind == "dotdot":
        (tmp_path / "sub").mkdir(exist_ok=True)
        return tmp_path / "sub" / ".." / target.name
    if kind == "symlink":
        link = tmp_path / f"link-{target.name}"
        link.symlink_to(target)
        return link
    if kind == "hardlink":
        link = tmp_path / f"hard-{target.name}"
        os.link(target, link)
        return link
    raise AssertionError(kind)


SPELLINGS = ["same", "relative", "dotdot", "symlink", "hardlink"]


# ---------------------------------------------------------------- outputs over inputs
@pytest.mark.parametrize("kind", SPELLINGS)
def test_lut_info_plot_over_the_table_is_refused(tmp_path, table_bytes, kind):
    table = tmp_path / "t.h5"
    table.write_bytes(table_bytes)
    plot = spell(kind, table, tmp_path)
    with Untouched(tmp_path) as u:
        r = invoke("lut", "info", table, "--plot", plot)
    one_error_line(r, str(plot), "--plot", "TABLE", NEVER)
    u.assert_unchanged()
    assert table.read_bytes() == table_bytes


def test_lut_bake_out_over_its_calibration_is_refused(tmp_path, calib):
    with Untouched(tmp_path) as u:
        r = invoke("lut", "bake", "--calib", calib, "--size", "32x16", "--scales", "1", "--out", calib, "--force")
    one_error_line(r, "c.yaml", "--out", "--calib", NEVER)
    u.assert_unchanged()


@pytest.mark.parametrize("kind", ["same", "hardlink"])
def test_export_out_over_the_checkpoint_is_refused(tmp_path, kind):
    ckpt = tmp_path / "m.pt"
    ckpt.write_bytes(b"PK\x03\x04 refused before it is read")
    out = spell(kind, ckpt, tmp_path)  # made before the snapshot
    with Untouched(tmp_path) as u:
        r = invoke("export", ckpt, "--format", "torchscript", "--out", out)
    one_error_line(r, str(out), "--out", "CHECKPOINT", NEVER)
    u.assert_unchanged()


def _eval_inputs(tmp_path: Path) -> tuple[Path, Path, Path]:
    data = tmp_path / "data"
    split = data / "splits" / "eigen" / "test_files.txt"
    split.parent.mkdir(parents=True)
    split.write_text("2011_09_26/2011_09_26_drive_0001_sync 0000000001 l\n")
    preds = tmp_path / "P.npy"
    np.save(preds, np.ones((1, 4, 8), np.float32))
    return data, split, preds


@pytest.mark.parametrize("option", ["--report", "--per-image", "--plot"])
def test_eval_outputs_over_the_predictions_are_refused(tmp_path, option):
    data, _, preds = _eval_inputs(tmp_path)
    out = spell("dotdot", preds, tmp_path)
    with Untouched(tmp_path) as u:
        r = invoke("eval", "--data", data, "--predictions", preds, option, out)
    one_error_line(r, "P.npy", option, "--predictions", NEVER)
    u.assert_unchanged()


def test_eval_per_image_over_the_split_file_is_refused(tmp_path):
    data, split, preds = _eval_inputs(tmp_path)
    other = tmp_path / "s.txt"
    shutil.copy(split, other)
    link = spell("symlink", split, tmp_path)
    with Untouched(tmp_path) as u:
        r = invoke("eval", "--data", data, "--predictions", preds, "--split-file", other, "--per-image", other)
        r2 = invoke("eval", "--data", data, "--predictions", preds, "--per-image", link)
    one_error_line(r, "s.txt", "--per-image", "--split-file", NEVER)
    one_error_line(r2, "link-test_files.txt", "--per-image", "--split", NEVER)
    u.assert_unchanged()


def test_eval_two_outputs_on_one_file_are_refused(tmp_path):
    data, _, preds = _eval_inputs(tmp_path)
    with Untouched(tmp_path) as u:
        r = invoke("eval", "--data", data, "--predictions", preds, "--report", tmp_path / "r.json",
                   "--per-image", tmp_path / "sub" / ".." / "r.json")
    one_error_line(r, "r.json", "--per-image and --report are the same file")
    u.assert_unchanged()


@pytest.mark.parametrize("option", ["--out", "--plot"])
@pytest.mark.parametrize("kind", ["same", "symlink", "hardlink"])
def test_calib_convert_over_its_source_is_refused(tmp_path, calib, option, kind):
    target = spell(kind, calib, tmp_path)
    with Untouched(tmp_path) as u:
        r = invoke("calib", "convert", calib, "--to", "kb4", option, target)
    one_error_line(r, str(target), option, "FILE", NEVER)
    u.assert_unchanged()


def test_calib_fit_out_over_its_points_is_refused(tmp_path):
    points = tmp_path / "p.csv"
    points.write_text("u,v,x,y,z\n1,2,0,0,1\n")
    with Untouched(tmp_path) as u:
        r = invoke("calib", "fit", "--points", points, "--model", "kb4", "--size", "64x32", "--out", points,
                   "--format", "kalibr")
    one_error_line(r, "p.csv", "--out", "--points", NEVER)
    u.assert_unchanged()


def test_predict_into_its_input_folder_never_overwrites_an_input(tmp_path):
    import cv2

    ckpt = tmp_path / "m.pt"
    ckpt.write_bytes(b"PK\x03\x04 refused before it is read")
    images = tmp_path / "imgs"
    images.mkdir()
    rng = np.random.default_rng(0)
    for name in ("img.png", "img_depth.png"):  # the second is named like the first one's colour map
        cv2.imwrite(str(images / name), rng.integers(0, 255, (32, 64, 3), dtype=np.uint8))
    with Untouched(tmp_path) as u:
        r = invoke("predict", images, "--checkpoint", ckpt, "--out", images)
    one_error_line(r, "img_depth.png", "--out", "IMAGE", NEVER)
    u.assert_unchanged()


@pytest.mark.slow  # loads a 70 MB checkpoint: 2 s on the busy 2-core machine
def test_predict_on_an_unreadable_image_leaves_no_output(tmp_path, ckpt_bytes):
    import cv2

    ckpt = tmp_path / "m.pt"
    ckpt.write_bytes(ckpt_bytes)
    images = tmp_path / "imgs"
    images.mkdir()
    cv2.imwrite(str(images / "a.png"), np.zeros((32, 64, 3), np.uint8))  # predicted and staged first
    (images / "b.png").write_bytes(b"\x89PNG\r\n\x1a\n" + b"\0" * 40)
    with Untouched(tmp_path) as u:
        r = invoke("predict", images, "--checkpoint", ckpt, "--out", tmp_path / "o" / "deeper", "--batch", "1")
    one_error_line(r, "b.png")
    u.assert_unchanged()  # no o/, no o/deeper/, no a_depth.npy, no temporary


def test_train_run_folder_over_its_config_is_refused(tmp_path):
    run = tmp_path / "run"
    run.mkdir()
    (run / "config.toml").write_text("[optim]\nmax_steps = 1\n")
    with Untouched(tmp_path) as u:
        r = invoke("train", "--config", run / "config.toml", "--run-dir", run, "--data", tmp_path)
    one_error_line(r, "config.toml", "--config", NEVER)
    u.assert_unchanged()


def test_synth_out_over_its_camera_file_is_refused(tmp_path, calib):
    with Untouched(tmp_path) as u:
        r = invoke("synth", calib, "--camera", calib, "--size", "64x32")
    one_error_line(r, "c.yaml", "OUT", "--camera", NEVER)
    u.assert_unchanged()


def test_demo_frames_1_is_refused_before_anything_starts(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    with Untouched(tmp_path) as u:
        r = invoke("demo", "out", "--frames", "1", "--camera", "kitti")
    one_error_line(r, "--frames", "at least 3")
    u.assert_unchanged()


# ---------------------------------------------------------------- the guard itself (hypothesis)
@settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(kind=st.sampled_from(SPELLINGS), depth=st.integers(0, 3), exists=st.booleans())
def test_any_spelling_of_an_input_is_refused(tmp_path, kind, depth, exists):
    """Relative, absolute, ``..``, symlink (dangling too) or hard link, behind ``depth`` more ``dN/..``: the
    same file is refused, existing or not (an input that is not there yet: an optional one); a file beside
    it is allowed."""
    case = tmp_path / f"case-{kind}-{depth}-{exists}"
    shutil.rmtree(case, ignore_errors=True)
    case.mkdir()
    target = case / "in.bin"
    if exists or kind == "hardlink":
        target.write_bytes(b"x")
    name = spell(kind, target, case)
    for i in range(depth):  # dN/.. in front: still the same file
        (case / f"d{i}").mkdir()
        name = case / f"d{i}" / ".." / os.path.relpath(name, case)
    assert same_file(name, target) and file_key(name) == file_key(target)
    with pytest.raises(UserError, match=NEVER):
        refuse_overwrite({"--out": name}, {"INPUT": target})
    refuse_overwrite({"--out": case / "other.bin"}, {"INPUT": target})  # another file: allowed
    refuse_overwrite({"--out": None}, {"INPUT": target, "--none": None})  # absent options are skipped


def test_different_files_with_equal_content_are_allowed(tmp_path):
    a, b = tmp_path / "a", tmp_path / "b"
    a.write_bytes(b"same")
    b.write_bytes(b"same")
    assert not same_file(a, b)
    refuse_overwrite({"--out": b}, {"IN": a})


# ---------------------------------------------------------------- one lock per run folder
def test_a_symlinked_run_folder_shares_its_targets_lock(tmp_path):
    (tmp_path / "runs" / "cc").mkdir(parents=True)
    (tmp_path / "runs" / "alias").symlink_to(tmp_path / "runs" / "cc")
    assert lock_path(tmp_path / "runs" / "alias") == lock_path(tmp_path / "runs" / "cc")
    assert lock_path(tmp_path / "runs" / "x" / ".." / "cc") == lock_path(tmp_path / "runs" / "cc")
    with exclusive(tmp_path / "runs" / "cc", "run folder"):
        with pytest.raises(UserError, match="another urdn process is writing this run folder"):
            with exclusive(tmp_path / "runs" / "alias", "run folder"):
                pass
    assert not lock_path(tmp_path / "runs" / "cc").exists()


def test_a_bake_through_a_symlink_conflicts_with_the_holder_of_its_target(tmp_path, calib, table_bytes):
    table = tmp_path / "t.h5"
    table.write_bytes(table_bytes)
    (tmp_path / "alias.h5").symlink_to(table)
    with exclusive(table, "table"):
        with Untouched(tmp_path) as u:
            r = invoke("lut", "bake", "--calib", calib, "--size", "32x16", "--scales", "1",
                       "--out", tmp_path / "alias.h5", "--force")
        one_error_line(r, "alias.h5", "another urdn process")
        u.assert_unchanged()


def test_a_non_utf8_name_in_the_lock_file_is_written_escaped(tmp_path, monkeypatch):
    monkeypatch.setattr(sys, "argv", ["urdn", "lut", "bake", "--out", "\udcff\udcfe.h5"])
    target = tmp_path / "\udcff\udcfe.h5"
    with exclusive(target, "table") as lp:
        text = lp.read_bytes().decode()
    assert "\\udcff\\udcfe.h5" in text and text.startswith(f"pid {os.getpid()}: urdn lut bake")
    assert not lp.exists()


# ---------------------------------------------------------------- nothing written on exit 2
def test_new_folder_removes_only_what_it_made(tmp_path):
    (tmp_path / "kept").mkdir()
    with pytest.raises(RuntimeError), new_folder(tmp_path / "kept" / "a" / "b"):
        raise RuntimeError("boom")
    assert sorted(p.name for p in tmp_path.rglob("*")) == ["kept"]
    with pytest.raises(RuntimeError), new_folder(tmp_path / "kept" / "a"):
        (tmp_path / "kept" / "a" / "file").write_text("x")  # not empty: kept, nothing removed
        raise RuntimeError("boom")
    assert (tmp_path / "kept" / "a" / "file").exists()
    with new_folder(tmp_path / "ok"):
        pass
    assert (tmp_path / "ok").is_dir()


# ---------------------------------------------------------------- write failures
def test_a_244_character_output_name_works(tmp_path, calib):
    name = "c" * 239 + ".yaml"
    assert len(temporary_name(tmp_path / name).name.encode()) <= 255
    r = invoke("calib", "convert", calib, "--out", tmp_path / name)
    assert r.exit_code == 0, r.stderr
    assert sorted(p.name for p in tmp_path.iterdir()) == sorted(["c.yaml", name])  # no temporary, no lock
    assert "brown_conrady" in (tmp_path / name).read_text()


def test_long_names_get_distinct_temporaries_and_their_stale_ones_are_found(tmp_path):
    from urdn_cli.fsutil import remove_stale

    a, b = tmp_path / ("x" * 240 + "a"), tmp_path / ("x" * 240 + "b")
    ta, tb = temporary_name(a), temporary_name(b)
    assert ta.name[:150] == tb.name[:150] and ta.name.split(".tmp-")[0] != tb.name.split(".tmp-")[0]
    dead = ta.parent / ta.name.replace(f"-{os.getpid()}-", "-999999999-")
    dead.write_text("left by a killed writer")
    assert remove_stale(a) == [dead] and remove_stale(b) == []


@pytest.mark.slow  # traces a ResNet-18: about 1.5 s
def test_export_into_a_folder_it_may_not_write_names_the_users_path(tmp_path, ckpt_bytes, monkeypatch):
    """Root may write anywhere, so the refusal of the folder is the OS's answer, simulated where the
    temporary is created."""
    import urdn_cli.fsutil as F

    ckpt = tmp_path / "m.pt"
    ckpt.write_bytes(ckpt_bytes)
    (tmp_path / "ro").mkdir()

    def refuse(tmp):
        raise PermissionError(errno.EACCES, "Permission denied", str(tmp))

    monkeypatch.setattr(F, "_create", refuse)
    with Untouched(tmp_path) as u:
        r = invoke("export", ckpt, "--format", "torchscript", "--out", tmp_path / "ro" / "m.ts")
    line = one_error_line(r, str(tmp_path / "ro" / "m.ts"), "permission denied")
    assert ".tmp-" not in line
    u.assert_unchanged()


def test_write_failure_names_the_path_and_the_cause(tmp_path, monkeypatch):
    import urdn_cli.fsutil as F

    out, tmp = tmp_path / "ds", tmp_path / ".ds.partial-1"
    e = write_failure(OSError(errno.ENOSPC, "No space left on device"), out, tmp)
    assert e.filename == str(out) and e.strerror == "cannot write: no space left on device"
    e = write_failure(OSError(f"cannot write {tmp}/a/b.png"), out, tmp)
    assert e.strerror == f"cannot write {out}/a/b.png"
    # numpy's short write names neither file nor cause: a full disk says so
    monkeypatch.setattr(F.shutil, "disk_usage", lambda p: shutil._ntuple_diskusage(10**9, 10**9, 0))
    e = write_failure(OSError("1311 requested and 992 written"), out, tmp)
    assert e.errno == errno.ENOSPC and e.strerror == "cannot write: no space left on device"
    with pytest.raises(OSError) as raised, atomic_path(tmp_path / "t.pt") as t:
        raise RuntimeError(f"[enforce fail at inline_container.cc:672] . PytorchStreamWriter failed writing {t}")
    assert raised.value.filename == str(tmp_path / "t.pt") and "no space left" in raised.value.strerror
    assert sorted(p.name for p in tmp_path.iterdir()) == []
    with pytest.raises(RuntimeError, match="not a write"), atomic_path(tmp_path / "u.pt"):  # other errors pass
        monkeypatch.undo()
        raise RuntimeError("not a write")


def _under_fsize(args: list, cap: int, cwd: Path, timeout: float = 240) -> subprocess.CompletedProcess:
    """``urdn ARGS`` in a child whose files may not grow past ``cap`` bytes (RLIMIT_FSIZE). No bytecode is
    written: CPython would write the cache files of this checkout cut short at the limit."""

    def limit() -> None:
        resource.setrlimit(resource.RLIMIT_FSIZE, (cap, cap))

    env = {**os.environ, "PYTHONPATH": str(REPO), "PYTHONDONTWRITEBYTECODE": "1", "OMP_NUM_THREADS": "1",
           "MPLBACKEND": "Agg"}
    return subprocess.run([sys.executable, "-m", "urdn_cli", *map(str, args)], capture_output=True, text=True,
                          timeout=timeout, preexec_fn=limit, env=env, cwd=cwd)


def _one_line(p: subprocess.CompletedProcess, *needles: str) -> str:
    """Exit 2 and one ``error:`` line (after a progress bar's last state, if any), no traceback."""
    assert p.returncode == 2, (p.returncode, p.stderr[-3000:])
    assert p.stderr.count("error: ") == 1 and "Traceback" not in p.stderr, p.stderr[-3000:]
    line = "error: " + p.stderr.split("error: ", 1)[1].strip()
    assert "\n" not in line, p.stderr[-3000:]
    for n in needles:
        assert n in line, (n, line)
    return line


@pytest.mark.slow  # two child processes, about 3 s each
def test_a_file_size_limit_mid_write_is_one_line_naming_the_file(tmp_path, calib, ckpt_bytes):
    with Untouched(tmp_path) as u:
        p = _under_fsize(["lut", "bake", "--calib", calib, "--size", "64x32", "--scales", "1", "--out", "t.h5"],
                         20000, tmp_path)
    line = _one_line(p, "t.h5", "file-size limit (ulimit -f) is 20000 bytes")
    assert ".tmp-" not in line
    u.assert_unchanged()
    ckpt = tmp_path / "m.pt"
    ckpt.write_bytes(ckpt_bytes)
    with Untouched(tmp_path) as u:
        # below the ~1.2 MB TorchScript file of the tests' narrow network (tests/disk.py)
        p = _under_fsize(["export", "m.pt", "--format", "torchscript", "--out", "m.ts"], 500_000, tmp_path)
    line = _one_line(p, "m.ts", "file-size limit")
    assert ".tmp-" not in line
    u.assert_unchanged()


@pytest.mark.slow  # a child process rendering a few frames, about 5 s
def test_synth_hitting_a_file_size_limit_names_its_folder_and_the_cause(tmp_path):
    with Untouched(tmp_path) as u:
        p = _under_fsize(["synth", "ds", "--size", "96x32", "--sequences", "1", "--frames", "3",
                          "--lidar-step", "2"], 30000, tmp_path)
    line = _one_line(p, "ds: cannot write", "file-size limit (ulimit -f) is 30000 bytes")
    assert "partial" not in line and "requested and" not in line
    u.assert_unchanged()


def test_write_text_atomic_under_a_long_name_leaves_only_the_file(tmp_path):
    path = tmp_path / ("n" * 250)
    write_text_atomic(path, "x")
    assert [p.name for p in tmp_path.iterdir()] == [path.name] and path.read_text() == "x"


# ---------------------------------------------------------------- training: config.toml after the data checks
@pytest.fixture(scope="module")
def kitti_tiny(tmp_path_factory) -> Path:
    from urdn_cli.data.synthetic.writer import SynthOptions, synthesize

    out = tmp_path_factory.mktemp("synth") / "kitti"
    synthesize(SynthOptions(out=out, camera="kitti", size=(174, 64), sequences=3, frames=5, seed=4,
                            lidar_azimuth_step=2.0))
    return out


@pytest.mark.slow  # renders a tiny dataset once (about 3 s), then two refused runs of about 3 s each
@pytest.mark.parametrize("damage", ["truncated", "wrong size"])
def test_a_training_split_with_bad_images_writes_no_run_folder(tmp_path, tmp_path_factory, kitti_tiny, damage,
                                                               monkeypatch):
    import cv2

    data = tmp_path / "kitti"
    shutil.copytree(kitti_tiny, data)
    train = [ln.split()[0] for ln in (data / "splits" / "eigen" / "train_files.txt").read_text().splitlines()]
    drives = {data / d.replace("_sync", "_extract") / "image_02" / "data" for d in train}
    for folder in drives:
        for png in folder.glob("*.png"):
            if damage == "truncated":
                png.write_bytes(png.read_bytes()[: png.stat().st_size // 2])
            else:
                cv2.imwrite(str(png), np.zeros((32, 88, 3), np.uint8))
    luts = tmp_path_factory.mktemp("luts")  # the table cache is a cache: kept outside the checked folder
    monkeypatch.chdir(tmp_path)
    with Untouched(tmp_path) as u:
        r = invoke("train", "--preset", "tiny", "--data", data, "--run-dir", "runs/x", "--set",
                   "data.size=96x32", "--set", "optim.batch_size=2", "--set", "optim.max_steps=1",
                   "--set", f'data.luts="{luts}"', "--set", "data.workers=0", "--quiet")
    one_error_line(r, ".png", "truncated" if damage == "truncated" else "88x32")
    u.assert_unchanged()  # no runs/ (made for the lock), no runs/x/config.toml, no lock file


def test_init_over_its_calibration_is_refused(tmp_path, calib):
    shutil.copy(calib, tmp_path / "urdn.toml")
    with Untouched(tmp_path) as u:
        r = invoke("init", tmp_path, "--calib", tmp_path / "urdn.toml")
    one_error_line(r, "urdn.toml", "--calib", NEVER)
    u.assert_unchanged()


def _tiny_train_args(data: Path, run: Path, luts: Path) -> list:
    return ["train", "--preset", "tiny", "--data", data, "--run-dir", run, "--set", "data.size=96x32",
            "--set", "optim.batch_size=2", "--set", "optim.max_steps=1", "--set", f'data.luts="{luts}"',
            "--set", "data.workers=0", "--quiet"]


@pytest.mark.slow  # the refused run opens its data first: about 3 s
def test_a_run_through_a_symlinked_folder_conflicts_with_the_run_in_its_target(tmp_path, tmp_path_factory,
                                                                              kitti_tiny, monkeypatch):
    (tmp_path / "runs" / "cc").mkdir(parents=True)
    (tmp_path / "runs" / "alias").symlink_to("cc")
    monkeypatch.chdir(tmp_path)
    with exclusive(Path("runs/cc"), "run folder"):  # a run in runs/cc
        with Untouched(tmp_path) as u:
            r = invoke(*_tiny_train_args(kitti_tiny, Path("runs/alias"), tmp_path_factory.mktemp("luts")))
        one_error_line(r, "runs/alias", "another urdn process is writing this run folder")
        u.assert_unchanged()


@pytest.mark.slow  # a child process that trains one step (no validation): about 20 s on the busy machine
def test_training_hitting_a_file_size_limit_is_one_line_naming_the_checkpoint(tmp_path, tmp_path_factory,
                                                                             kitti_tiny):
    args = [*_tiny_train_args(kitti_tiny, tmp_path / "run", tmp_path_factory.mktemp("luts")),
            "--set", "run.validate=false"]
    p = _under_fsize(args, 3_000_000, tmp_path, timeout=400)
    line = _one_line(p, str(tmp_path / "run" / "checkpoints"), "file-size limit (ulimit -f) is 3000000 bytes")
    assert ".tmp-" not in line
