"""Issue 25, part B: dataset-relative paths (split lines, layout files, split names) resolve inside the
dataset root after ``realpath``; anything else is one line, exit 2, nothing read and nothing written."""

from __future__ import annotations

import os
import posixpath
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from urdn_cli.data.paths import inside, within
from urdn_cli.data.splits import split_path
from urdn_cli.errors import UserError

from .harness import Untouched, invoke, one_error_line

LEAVES = "leaves the dataset folder"
DRIVE = "2011_09_26_drive_0001_sync"


def kitti_root(tmp_path: Path) -> Path:
    """The least a KITTI raw root needs to be detected: ``<date>/calib_cam_to_cam.txt``."""
    root = tmp_path / "data"
    (root / "2011_09_26").mkdir(parents=True)
    (root / "2011_09_26" / "calib_cam_to_cam.txt").write_text("calib_time: 09-Jan-2012 13:57:47\n")
    return root


def outside_drive(tmp_path: Path) -> Path:
    """A drive folder beside the dataset (what an escaping line would read)."""
    d = tmp_path / "outside" / DRIVE / "image_02"
    d.mkdir(parents=True)
    (d / "timestamps.txt").write_text("2011-09-26 13:02:25.964389445\n" * 3)
    return d.parent


def _eval(tmp_path: Path, root: Path, line: str, *extra: str):
    split = tmp_path / "s.txt"
    split.write_text(line + "\n")
    preds = tmp_path / "P.npy"
    np.save(preds, np.ones((1, 4, 8), np.float32))
    with Untouched(tmp_path) as u:
        r = invoke("eval", "--data", root, "--split-file", split, "--predictions", preds, "--camera", "rectified",
                   *extra)
    return r, u


def test_a_split_line_leaving_the_dataset_is_refused(tmp_path):
    root = kitti_root(tmp_path)
    outside_drive(tmp_path)
    r, u = _eval(tmp_path, root, f"../outside/{DRIVE} 0000000001 l")
    one_error_line(r, "outside", "split line folder", LEAVES)
    u.assert_unchanged()


def test_a_split_line_with_dotdot_that_stays_inside_is_read(tmp_path):
    """``2011_09_26/../2011_09_26/…`` is inside: refused later for what is missing, not for leaving."""
    root = kitti_root(tmp_path)
    r, u = _eval(tmp_path, root, f"2011_09_26/../2011_09_26/{DRIVE} 0000000001 l")
    line = one_error_line(r)
    assert LEAVES not in line
    u.assert_unchanged()


def test_a_symlinked_drive_out_of_the_dataset_is_refused(tmp_path):
    root = kitti_root(tmp_path)
    (root / "2011_09_26" / DRIVE).symlink_to(outside_drive(tmp_path))
    r, u = _eval(tmp_path, root, f"2011_09_26/{DRIVE} 0000000001 l")
    one_error_line(r, DRIVE, LEAVES, str((tmp_path / "outside" / DRIVE).resolve()))
    u.assert_unchanged()


def test_a_woodscape_image_symlinked_out_of_the_dataset_is_refused(tmp_path):
    root = tmp_path / "ws"
    (root / "rgb_images").mkdir(parents=True)
    secret = tmp_path / "secret.png"
    secret.write_bytes(b"\x89PNG\r\n\x1a\n")
    (root / "rgb_images" / "00001_FV.png").symlink_to(secret)
    split = tmp_path / "s.txt"
    split.write_text("00001_FV\n")
    np.save(tmp_path / "P.npy", np.ones((1, 4, 8), np.float32))
    with Untouched(tmp_path) as u:
        r = invoke("eval", "--data", root, "--split-file", split, "--predictions", tmp_path / "P.npy")
    one_error_line(r, "00001_FV.png", "image", LEAVES)
    u.assert_unchanged()


def test_a_split_name_leading_out_of_splits_is_refused(tmp_path):
    root = kitti_root(tmp_path)
    np.save(tmp_path / "P.npy", np.ones((1, 4, 8), np.float32))
    with Untouched(tmp_path) as u:
        r = invoke("eval", "--data", root, "--split", "../../x", "--predictions", tmp_path / "P.npy")
    one_error_line(r, "'../../x'", "leads out of", "--split-file")
    u.assert_unchanged()
    with pytest.raises(UserError, match="leads out of"):
        split_path(root, "/etc", "test")
    assert split_path(root, "eigen_zhou", "train") == root / "splits" / "eigen_zhou" / "train_files.txt"


def test_training_on_a_split_leaving_the_dataset_writes_nothing(tmp_path, monkeypatch):
    root = kitti_root(tmp_path)
    outside_drive(tmp_path)
    split = root / "splits" / "eigen" / "train_files.txt"
    split.parent.mkdir(parents=True)
    split.write_text(f"../outside/{DRIVE} 0000000001 l\n")
    monkeypatch.chdir(tmp_path)
    with Untouched(tmp_path) as u:
        r = invoke("train", "--preset", "tiny", "--data", root, "--run-dir", tmp_path / "run",
                   "--set", "data.size=96x32")
    one_error_line(r, "outside", LEAVES)
    u.assert_unchanged()


# ---------------------------------------------------------------- properties (hypothesis)
SEGMENT = st.sampled_from(["a", "b", "..", ".", "data", "c d"])


@settings(max_examples=60, deadline=None)
@given(parts=st.lists(SEGMENT, max_size=8))
def test_within_agrees_with_the_normalised_path(parts):
    """Without symlinks a path's realpath is its normalised spelling: anything that normalises out of
    the root escapes, anything that normalises inside it (``../data/a`` back into ``/r/data``) does not."""
    root = "/r/data"
    joined = posixpath.normpath(posixpath.join(root, *parts)) if parts else root
    expect = joined == root or joined.startswith(root + "/")
    assert within(root, joined) is expect
    assert within("/", joined)  # everything is inside the file system's root


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(parts=st.lists(SEGMENT, max_size=6), through=st.sampled_from([None, "in", "out"]))
def test_inside_accepts_exactly_the_paths_that_resolve_inside(tmp_path, parts, through):
    """Real folders with a symlink pointing inside (``in``) and one pointing out (``out``): a path through
    ``out`` is refused, one through ``in`` is treated as its target; ``..`` is resolved the same way."""
    root = tmp_path / "data"
    if not root.exists():
        (root / "sub").mkdir(parents=True)
        (tmp_path / "elsewhere").mkdir()
        (root / "in").symlink_to(root / "sub")
        (root / "out").symlink_to(tmp_path / "elsewhere")
    rel = ([through] if through else []) + parts
    path = root.joinpath(*rel) if rel else root
    base = {None: str(root), "in": str(root / "sub"), "out": str(tmp_path / "elsewhere")}[through]
    # model: resolve the rest lexically from the symlink's target, then ask if that is under the root
    lexical = posixpath.normpath(posixpath.join(base, *parts)) if parts else base
    expect = os.path.commonpath([lexical, str(root)]) == str(root)
    if expect:
        assert inside(root, path) == path
    else:
        with pytest.raises(UserError, match=LEAVES):
            inside(root, path)
