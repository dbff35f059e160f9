"""The ground-truth cache: round trip, key checks, invalidation when an input changes."""

import os

import numpy as np

from urdn_cli.evaluate import cache as C
from urdn_cli.evaluate.groundtruth import SparseDepth


def _maps():
    return [SparseDepth((4, 5), np.array([0, 7, 19]), np.array([1.5, 2.0, 80.0], np.float32)),
            SparseDepth((3, 3), np.array([], np.int64), np.array([], np.float32)),
            SparseDepth((4, 5), np.array([3]), np.array([9.25], np.float32))]


def test_round_trip(tmp_path):
    p = C.save(tmp_path / "c" / "gt.npz", "k1", _maps())
    back = C.load(p, "k1")
    assert back is not None and len(back) == 3
    for a, b in zip(_maps(), back, strict=True):
        assert a.shape == b.shape
        np.testing.assert_array_equal(a.index, b.index)
        np.testing.assert_array_equal(a.value, b.value)
        np.testing.assert_array_equal(a.dense(), b.dense())
    assert not [f for f in os.listdir(tmp_path / "c") if f != "gt.npz"]  # no temporary left behind


def test_other_key_or_bad_file_is_a_miss(tmp_path):
    p = C.save(tmp_path / "gt.npz", "k1", _maps())
    assert C.load(p, "k2") is None
    assert C.load(tmp_path / "absent.npz", "k1") is None
    (tmp_path / "junk.npz").write_bytes(b"junk")
    assert C.load(tmp_path / "junk.npz", "k1") is None


def test_key_changes_with_inputs(tmp_path):
    f = tmp_path / "scan.bin"
    calib = tmp_path / "calib.txt"
    f.write_bytes(b"\0" * 16)
    calib.write_text("a")

    def key():
        k = C.KeyBuilder("velodyne", "rectified")
        k.add("line 1")
        k.add_file_stat(f)
        k.add_file_content(calib)
        return k.hexdigest()

    k0 = key()
    assert key() == k0
    calib.write_text("b")
    k1 = key()
    assert k1 != k0
    f.write_bytes(b"\0" * 32)
    assert key() != k1
