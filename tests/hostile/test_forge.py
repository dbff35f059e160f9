"""The hostile-file builders (``forge.py``) make what they claim: otherwise ``test_sizes.py`` would test
files that no reader could be fooled by."""

from __future__ import annotations

import zipfile
import zlib

import cv2
import numpy as np

from . import forge


def test_zeros_deflate_inflates_to_the_prefix_and_the_zeros():
    n = 3 * forge.CHUNK + 5  # repeated blocks and a tail
    raw = zlib.decompressobj(-15).decompress(forge.zeros_deflate(n, b"head"))
    assert len(raw) == n + 4 and raw[:4] == b"head" and raw.count(0) == n
    assert len(forge.zeros_deflate(n)) < n // 500  # ~1000:1, as a real bomb


def test_zero_png_is_a_valid_png_of_zeros(tmp_path):
    path = forge.zero_png(tmp_path / "z.png", 4000, 3000)  # 11 blocks of 1 MiB and a tail
    img = cv2.imread(str(path), cv2.IMREAD_UNCHANGED)
    assert img.shape == (3000, 4000) and img.dtype == np.uint8 and not img.any()
    assert path.stat().st_size < 4000 * 3000 // 500


def test_write_zip_declares_what_it_is_told(tmp_path):
    member = forge.bomb_member("big.npy", 10**9, forge.npy_header((250, 1000, 1000)))
    path = forge.write_zip(tmp_path / "b.npz", [("a.txt", b"abc", 0, 3, zlib.crc32(b"abc")), member])
    with zipfile.ZipFile(path) as z:
        info = {i.filename: i for i in z.infolist()}
        assert z.read("a.txt") == b"abc"
        assert info["big.npy"].file_size == 10**9 and info["big.npy"].compress_size < 2 * 10**6
        with z.open("big.npy") as f:
            assert np.lib.format.read_magic(f) == (1, 0)
            assert np.lib.format.read_array_header_1_0(f)[0] == (250, 1000, 1000)


def test_forged_jpeg_claims_the_size_given(tmp_path):
    path = forge.forged_jpeg(tmp_path / "f.jpg", 20000, 12345)
    data = path.read_bytes()
    i = data.find(b"\xff\xc0")
    assert int.from_bytes(data[i + 5:i + 7], "big") == 12345 and int.from_bytes(data[i + 7:i + 9], "big") == 20000



def test_forged_avi_declares_the_size_given(tmp_path):
    cap = cv2.VideoCapture(str(forge.forged_avi(tmp_path / "v.avi", 12000, 9000)))
    try:
        assert cap.isOpened()
        assert (cap.get(cv2.CAP_PROP_FRAME_WIDTH), cap.get(cv2.CAP_PROP_FRAME_HEIGHT)) == (12000, 9000)
    finally:
        cap.release()
    assert [p.name for p in tmp_path.iterdir()] == ["v.avi"]
