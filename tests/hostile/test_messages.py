"""Misleading messages and caches' places (issue 25, part C2): a refused pickle named as a Python object
(torch 2.13's wording), no advice to load unsafely, ``data.size=0x0`` read as a size, ``--scales`` bounded,
a split line's byte-order mark, no blank line before an error, and the evaluation cache's fallback said on
stderr. Refusals: exit 2, one ``error:`` line naming the file or option and the cause, the input unchanged,
nothing new on disk."""

from __future__ import annotations

import io
import json
import os
import re
from pathlib import Path

import numpy as np
import pytest
import torch

from urdn_cli.cli.common import progress_bar

from .harness import Untouched, invoke, one_error_line
from .values_data import TRAIN, kitti_copy


class _Payload:
    """Unpickling this would run ``os.system`` (a blocked module in torch 2.13's weights-only reader)."""

    def __init__(self, marker: Path) -> None:
        self.marker = marker

    def __reduce__(self):
        return (os.system, (f"touch {self.marker}",))


def _payload_file(path: Path, marker: Path) -> Path:
    torch.save({"format": "urdn-checkpoint", "schema_version": 2, "models": {"depth": _Payload(marker)}}, path)
    return path


# ----- a refused pickle -----

def test_refused_pickle_is_named_a_python_object_not_a_torch_file(tmp_path):
    ck = _payload_file(tmp_path / "evil.pt", tmp_path / "PWNED")
    (tmp_path / "a.png").write_bytes(b"")  # never read: the checkpoint is refused first
    for args in (["predict", str(tmp_path / "a.png"), "--checkpoint", str(ck), "--out", str(tmp_path / "pred")],
                 ["export", str(ck), "--format", "torchscript", "--out", str(tmp_path / "m.ts.pt")]):
        with Untouched(tmp_path) as u:
            r = invoke(*args)
        line = one_error_line(r, "evil.pt", "holds a Python object (posix.system), not weights")
        assert "not a torch file" not in line and "weights_only" not in line
        u.assert_unchanged()  # and no PWNED: nothing ran


@pytest.mark.full_width  # pretrained ResNet weights fit the full width only (tests/disk.py)
def test_pretrained_pickle_is_refused_without_torchs_advice_to_load_it_unsafely(tmp_path, tmp_path_factory,
                                                                                 monkeypatch):
    data = kitti_copy(tmp_path_factory, tmp_path / "d")
    w = _payload_file(tmp_path / "r18.pth", tmp_path / "PWNED")
    monkeypatch.chdir(tmp_path)
    with Untouched(tmp_path) as u:
        r = invoke("train", "--data", str(data), "--run-dir", str(tmp_path / "r"), *TRAIN,
                   "--set", f'model.pretrained="{w}"')
    line = one_error_line(r, "r18.pth", "refused: it holds a Python object (posix.system), not weights")
    assert "weights_only" not in line and "Re-running" not in line and "trusted source" not in line
    u.assert_unchanged()


@pytest.mark.full_width  # pretrained ResNet weights fit the full width only (tests/disk.py)
def test_raw_pickle_as_pretrained_weights_names_the_operand_not_the_advice(tmp_path, tmp_path_factory, monkeypatch):
    import pickle

    data = kitti_copy(tmp_path_factory, tmp_path / "d")
    (tmp_path / "w.pth").write_bytes(pickle.dumps({"conv1.weight": [1.0]}, protocol=4))
    monkeypatch.chdir(tmp_path)
    with Untouched(tmp_path) as u:
        r = invoke("train", "--data", str(data), "--run-dir", str(tmp_path / "r"), *TRAIN,
                   "--set", f'model.pretrained="{tmp_path / "w.pth"}"')
    line = one_error_line(r, "w.pth", "cannot read pretrained weights")
    assert "weights_only" not in line and "Weights only load failed" not in line
    u.assert_unchanged()


# ----- sizes written as TOML reads them -----

@pytest.mark.parametrize("size", ["0x0", "0x40", "0X20"])
def test_set_size_0x0_is_a_size_not_a_hexadecimal_number(tmp_path, monkeypatch, size):
    monkeypatch.chdir(tmp_path)
    with Untouched(tmp_path) as u:
        r = invoke("train", "--data", str(tmp_path / "d"), "--run-dir", str(tmp_path / "r"),
                   "--set", f"data.size={size}")
    line = one_error_line(r, "--set", "data.size must be positive", repr(size))
    assert "must be str" not in line
    u.assert_unchanged()


def test_unquoted_size_in_a_config_file_is_named_as_toml_hex(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    (tmp_path / "c.toml").write_text("[data]\nsize = 0x0\n")
    with Untouched(tmp_path) as u:
        r = invoke("train", "--data", str(tmp_path / "d"), "--run-dir", str(tmp_path / "r"),
                   "--config", str(tmp_path / "c.toml"))
    one_error_line(r, "c.toml", "data.size must be a quoted string", "hexadecimal")
    u.assert_unchanged()


@pytest.mark.parametrize("scales, most", [("100", 6), ("7", 6), ("1000000000000", 6)])
def test_lut_scales_bounded_by_the_size(tmp_path, tmp_path_factory, scales, most):
    data = kitti_copy(tmp_path_factory, tmp_path / "d")
    calib = data / "2011_09_26" / "calib_cam_to_cam.txt"
    with Untouched(tmp_path) as u:
        r = invoke("lut", "bake", "--calib", str(calib), "--camera", "02", "--size", "64x32", "--scales", scales,
                   "--out", str(tmp_path / "t.h5"))
    line = one_error_line(r, "--scales", f"at most {most} for 64x32")
    assert not re.search(r"\d{6,}x", line)  # no 10^30-pixel sizes suggested
    u.assert_unchanged()


# ----- a byte-order mark in a split file -----

def test_byte_order_mark_in_a_split_line_is_not_read_as_a_folder(tmp_path, tmp_path_factory):
    data = kitti_copy(tmp_path_factory, tmp_path / "d")
    plain = (data / "splits" / "eigen" / "test_files.txt").read_text()
    (tmp_path / "bom.txt").write_text("\ufeff" + plain.replace("\n", "\n\ufeff", 1), encoding="utf-8")
    (tmp_path / "plain.txt").write_text(plain)
    n = len([ln for ln in plain.splitlines() if ln.strip()])
    np.save(tmp_path / "p.npy", np.full((n, 32, 96), 10.0, np.float32))
    reports = {}
    with Untouched(tmp_path) as u:
        for name in ("plain.txt", "bom.txt"):
            r = invoke("eval", "--data", str(data), "--split-file", str(tmp_path / name),
                       "--predictions", str(tmp_path / "p.npy"), "--no-cache", "--json")
            assert r.exit_code == 0, r.stderr
            reports[name] = json.loads(r.stdout)["metrics"]
    u.assert_unchanged()
    assert reports["bom.txt"] == reports["plain.txt"] and reports["plain.txt"]["abs_rel"] > 0


# ----- no blank line before an error -----

def test_progress_bar_off_a_terminal_prints_no_blank_line():
    from rich.console import Console

    for transient, task in ((False, False), (True, False), (True, True)):
        buf = io.StringIO()
        con = Console(file=buf, force_terminal=False)
        with progress_bar(console=con, transient=transient) as bar:
            if task:
                bar.update(bar.add_task("x", total=3), completed=1)
        assert buf.getvalue() == "", (transient, task, buf.getvalue())
    buf = io.StringIO()
    with progress_bar(console=Console(file=buf, force_terminal=False, width=60)) as bar:
        bar.update(bar.add_task("x", total=3), completed=3)
    out = buf.getvalue()  # the bar's last state once, for a log: no blank line before or after it
    assert out.count("\n") == 1 and out.endswith("\n") and out.strip(), repr(out)
    bar = progress_bar(console=Console(file=(buf := io.StringIO()), force_terminal=False))
    bar.stop()  # never started: nothing
    assert buf.getvalue() == ""


@pytest.mark.parametrize("args", [["demo", "OUT", "--minutes", "nan"],
                                  ["synth", "OUT", "--size", "64x32", "--frames", "2", "--lidar-step", "5"]])
def test_error_inside_a_progress_display_has_no_blank_line_before_it(tmp_path, args):
    args = [str(tmp_path / "out") if a == "OUT" else a for a in args]
    with Untouched(tmp_path) as u:
        r = invoke(*args)
    one_error_line(r)
    assert r.stderr.startswith("error: ") and r.stderr.count("\n") == 1, repr(r.stderr)
    u.assert_unchanged()


# ----- the evaluation cache's place -----

def test_eval_cache_fallback_is_said_on_stderr(tmp_path, tmp_path_factory, monkeypatch):
    """A dataset the user cannot write to: the ground-truth cache goes to $XDG_CACHE_HOME/urdn, and a note
    on stderr says so (as --help does)."""
    from urdn_cli.evaluate import cache

    data = kitti_copy(tmp_path_factory, tmp_path / "d")
    n = len([ln for ln in (data / "splits" / "eigen" / "test_files.txt").read_text().splitlines() if ln.strip()])
    np.save(tmp_path / "p.npy", np.full((n, 32, 96), 10.0, np.float32))
    real = os.access
    monkeypatch.setattr(cache.os, "access", lambda p, mode: False if mode == os.W_OK and Path(p).resolve()
                        == data.resolve() else real(p, mode))  # what root cannot make: a read-only dataset
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "xdg"))
    r = invoke("eval", "--data", str(data), "--predictions", str(tmp_path / "p.npy"), "--json")
    assert r.exit_code == 0, r.stderr
    cached = json.loads(r.stdout)["ground_truth"]["cache"]
    assert Path(cached).parent == tmp_path / "xdg" / "urdn" and Path(cached).is_file()
    notes = [ln for ln in r.stderr.splitlines() if ln.startswith("note: ")]
    assert notes == [f"note: {data} is not writable: the ground-truth cache is {cached}"]
    assert not (data / ".urdn_cache").exists()
    help_text = " ".join(invoke("eval", "--help").stdout.replace("│", " ").split())
    assert "~/.cache/urdn when the data folder is read-only" in help_text


def test_a_fifo_given_as_split_file_is_named_a_fifo_not_missing(tmp_path):
    from .harness import cli_under_cap, one_error_line_proc

    fifo = tmp_path / "test_files.txt"
    os.mkfifo(fifo)
    with Untouched(tmp_path) as u:
        # in a child with a timeout: a reader that opened the FIFO would block there, not here
        p = cli_under_cap(["eval", "--data", str(tmp_path), "--split-file", str(fifo), "--predictions",
                           str(tmp_path / "p.npy")], timeout=60)
    u.assert_unchanged()
    line = one_error_line_proc(p, str(fifo), "FIFO")
    assert "not found" not in line
