"""Property tests over damaged files of every kind urdn reads back (table, checkpoint, predictions,
ground-truth cache): any truncation, any random bytes, any flipped byte gives the one-line UserError
(or, for the cache, a miss), never another exception. Calibration files: tests/calib/test_fuzz.py."""

from __future__ import annotations

import atexit
import io
import shutil
import tempfile
from pathlib import Path

import numpy as np
import pytest
import torch
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from urdn_cli import lut
from urdn_cli.errors import UserError
from urdn_cli.evaluate import cache
from urdn_cli.evaluate.groundtruth import SparseDepth
from urdn_cli.evaluate.sources import load_predictions
from urdn_cli.nets.checkpoint import Checkpoint, load_checkpoint

from .lut.fixtures import kitti02

FUZZ = settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow])
_DIR = Path(tempfile.mkdtemp(prefix="urdn-fuzz-"))
# hypothesis examples cannot take pytest's tmp_path (one folder per test, not per example): this module's own
# folder goes when the process ends, so a test run leaves nothing in $TMPDIR
atexit.register(shutil.rmtree, _DIR, True)


def _table_bytes() -> bytes:
    path = _DIR / "kitti_02_32x16.h5"
    lut.save(lut.bake(kitti02(), (32, 16), scales=2), path)
    return path.read_bytes()


def _checkpoint_bytes() -> bytes:
    ck = Checkpoint(config={"run": {"preset": "tiny"}}, camera=kitti02().scaled(64, 32).to_dict(), size=(64, 32),
                    output="depth", depth_range=(0.1, 100.0), arch={"encoder_layers": 18},
                    models={"depth": {"w": torch.arange(64, dtype=torch.float32)}}, step=3)
    buf = io.BytesIO()
    torch.save(ck.to_dict(), buf)
    return buf.getvalue()


def _npz_bytes() -> bytes:
    buf = io.BytesIO()
    np.savez(buf, depth=np.linspace(1, 50, 2 * 8 * 16, dtype=np.float32).reshape(2, 8, 16))
    return buf.getvalue()


def _cache_bytes() -> tuple[bytes, str]:
    key = "k" * 64
    maps = [SparseDepth((8, 16), np.array([0, 5, 17, 100], np.int64), np.array([1.0, 2.0, 3.0, 4.0], np.float32)),
            SparseDepth((8, 16), np.array([3, 127], np.int64), np.array([7.0, 9.5], np.float32))]
    path = cache.save(_DIR / "gt.npz", key, maps)
    return path.read_bytes(), key


TABLE, CKPT, NPZ = _table_bytes(), _checkpoint_bytes(), _npz_bytes()
CACHE, CACHE_KEY = _cache_bytes()


def damaged(original: bytes):
    """A truncation, random bytes, or the original with a few bytes overwritten."""
    n = len(original)
    return st.one_of(
        st.integers(0, n - 1).map(lambda k: original[:k]),
        st.binary(min_size=0, max_size=2048),
        st.lists(st.tuples(st.integers(0, n - 1), st.integers(0, 255)), min_size=1, max_size=8).map(
            lambda edits: _edit(original, edits)),
    )


def _edit(original: bytes, edits) -> bytes:
    b = bytearray(original)
    for i, v in edits:
        b[i] = v
    return bytes(b)


def _write(name: str, data: bytes) -> Path:
    path = Path(tempfile.mkdtemp(dir=_DIR)) / name
    path.write_bytes(data)
    return path


@FUZZ
@given(damaged(TABLE))
def test_damaged_table(data):
    path = _write("kitti_02_32x16.h5", data)
    try:
        table = lut.load(path)
    except UserError as e:
        assert str(e).startswith(f"{path}: ") and "\n" not in str(e)
    else:  # the damage missed everything that is checked: it is still a table of that size
        assert table.size == (32, 16)
    # training never overwrites it, whatever it holds: it uses it or stops with one line
    try:
        lut.get_or_bake(kitti02(), (32, 16), scales=2, folder=path.parent)
    except UserError as e:
        assert str(e).startswith(f"{path}: ") and "--force" in str(e)
    assert path.read_bytes() == data


@FUZZ
@given(damaged(CKPT))
def test_damaged_checkpoint(data):
    path = _write("last.pt", data)
    try:
        ck = load_checkpoint(path)
    except UserError as e:
        assert str(e).startswith(f"{path}: ") and "\n" not in str(e)
    else:
        assert ck.size == (64, 32)


@FUZZ
@given(damaged(NPZ))
def test_damaged_predictions(data):
    path = _write("pred.npz", data)
    try:
        p = load_predictions(path, 2, None, ["a 1 l", "a 2 l"])
    except UserError as e:
        assert str(e).startswith(f"{path}: ") and "\n" not in str(e)
    else:
        assert p.arrays.shape[0] == 2 and p.arrays.ndim == 3


@FUZZ
@given(damaged(CACHE))
def test_damaged_cache_is_a_miss_or_consistent(data):
    path = _write("gt.npz", data)
    maps = cache.load(path, CACHE_KEY)
    if maps is not None:  # whatever it gives back is usable: indices inside their maps, finite values
        for m in maps:
            assert m.index.size == m.value.size and np.isfinite(m.value).all()
            assert (m.index >= 0).all() and (m.index < m.shape[0] * m.shape[1]).all()


def test_fixtures_are_valid():
    """The originals load (so the properties above test damage, not a broken fixture)."""
    assert lut.load(_write("kitti_02_32x16.h5", TABLE)).num_scales == 2
    assert load_checkpoint(_write("last.pt", CKPT)).step == 3
    assert len(cache.load(_write("gt.npz", CACHE), CACHE_KEY)) == 2
    assert cache.load(_write("gt.npz", CACHE), "other") is None


@pytest.mark.parametrize("cut", [0, 10, 100, 1000])
def test_truncated_npy_predictions(cut):
    buf = io.BytesIO()
    np.save(buf, np.ones((2, 8, 16), np.float32))
    path = _write("pred.npy", buf.getvalue()[:cut])
    with pytest.raises(UserError, match="cannot read predictions|must be N×H×W|holds"):
        load_predictions(path, 2, None, ["a", "b"])
