"""The pure parts of the size checks, in process and fast: ``images.header`` reads the size OpenCV
decodes for every format urdn accepts, ``images.complete`` tells a cut file from a whole one, and the
``inputs`` checks refuse special files and forged declarations with the messages the CLI prints."""

from __future__ import annotations

import os

import cv2
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from urdn_cli import images, inputs
from urdn_cli.errors import UserError

from . import forge

FORMATS = [".png", ".jpg", ".bmp", ".ppm", ".pgm", ".tiff"]


def _encoded(ext: str, w: int, h: int, seed: int = 0) -> bytes:
    img = np.random.default_rng(seed).integers(0, 255, (h, w, 3), dtype=np.uint8)
    ok, buf = cv2.imencode(ext, img[..., 0] if ext == ".pgm" else img)
    assert ok
    return buf.tobytes()


@settings(max_examples=40, deadline=None)
@given(st.sampled_from(FORMATS), st.integers(1, 80), st.integers(1, 80))
def test_header_size_is_the_decoded_size(ext, w, h):
    data = _encoded(ext, w, h)
    fmt, hw, hh = images.header(data)
    decoded = cv2.imdecode(np.frombuffer(data, np.uint8), cv2.IMREAD_UNCHANGED)
    assert (hw, hh) == (decoded.shape[1], decoded.shape[0]) == (w, h)
    assert images.complete(fmt, data)


@pytest.mark.parametrize("progressive", [0, 1])
def test_every_cut_of_a_jpeg_after_its_header_is_incomplete(progressive):
    ok, buf = cv2.imencode(".jpg", np.random.default_rng(1).integers(0, 255, (40, 56, 3), dtype=np.uint8),
                           [cv2.IMWRITE_JPEG_PROGRESSIVE, progressive])
    data = buf.tobytes()
    assert images.header(data) == ("jpeg", 56, 40) and images.complete("jpeg", data)
    cuts = range(len(data) // 3, len(data) - 1, 37)
    assert cuts and not any(images.complete("jpeg", data[:k]) for k in cuts)


def test_a_cut_jpeg_with_an_exif_thumbnail_is_incomplete():
    """The thumbnail inside APP1 has its own scan and end marker: only the image's own count."""
    import struct

    rng = np.random.default_rng(2)
    thumb = cv2.imencode(".jpg", rng.integers(0, 255, (16, 16, 3), dtype=np.uint8))[1].tobytes()
    main = cv2.imencode(".jpg", rng.integers(0, 255, (64, 96, 3), dtype=np.uint8))[1].tobytes()
    payload = b"Exif\x00\x00" + thumb
    data = main[:2] + b"\xff\xe1" + struct.pack(">H", len(payload) + 2) + payload + main[2:]
    assert images.header(data) == ("jpeg", 96, 64) and images.complete("jpeg", data)
    assert not images.complete("jpeg", data[: len(data) * 2 // 3])


def test_a_cut_png_is_incomplete():
    data = _encoded(".png", 64, 48)
    assert not images.complete("png", data[: len(data) - 20]) and images.complete("png", data)


@pytest.mark.parametrize("data", [b"", b"\x89PNG\r\n\x1a\n", b"\xff\xd8\xff\xda\x00\x02", b"GIF89a" + bytes(40),
                                  b"II*\x00" + bytes(4), b"P6\n#only a comment\n"])
def test_damaged_or_unknown_headers_give_none(data):
    assert images.header(data) is None


def test_probe_refuses_a_size_over_the_pixel_budget_before_decoding(tmp_path):
    p = forge.zero_png(tmp_path / "wide.png", 16384, 8193)  # sides within MAX_SIDE, pixels over 2**27
    with pytest.raises(UserError, match=r"declares 16384x8193 = 134234112 px, over the limit of 134217728 px"):
        images.probe(p)


def test_special_files_and_sizes(tmp_path):
    fifo = tmp_path / "f"
    os.mkfifo(fifo)
    with pytest.raises(UserError, match=r"f: is a FIFO \(named pipe\), not an image$"):
        inputs.read_bytes(fifo, "image", 100)
    with pytest.raises(UserError, match=r": is a folder, not a split file$"):
        inputs.read_text(tmp_path, "split file")
    with pytest.raises(FileNotFoundError):  # read_text keeps Path.read_text's error for the callers' messages
        inputs.read_text(tmp_path / "none", "split file")
    big = tmp_path / "big.txt"
    big.write_bytes(b"x" * 2000)
    with pytest.raises(UserError, match=r"2000 bytes is over the 1000 bytes limit of a split file"):
        inputs.read_text(big, "split file", 1000)
    assert inputs.read_bytes(big, "split file", 2000) == b"x" * 2000


def test_npy_header_against_the_bytes_that_follow(tmp_path):
    p = tmp_path / "a.npy"
    np.save(p, np.ones((3, 4), np.float32))
    inputs.check_npy(p, "array", 10**6)  # whole: passes
    p.write_bytes(p.read_bytes()[:-1])
    with pytest.raises(UserError, match=r"declares 48 bytes but only 47 bytes follow its header"):
        inputs.check_npy(p, "array", 10**6)
    with pytest.raises(UserError, match=r"declares 48 bytes, over the 40 bytes limit of an array"):
        inputs.check_npy(p, "array", 40)


def test_zip_ratio_bound_refuses_a_deflated_member(tmp_path):
    p = forge.write_zip(tmp_path / "c.pt", [forge.bomb_member("archive/data/0", 64 * 2**20)])
    assert inputs.check_zip(p, "checkpoint", 2**30) == 64 * 2**20  # no ratio bound: within the size bound
    with pytest.raises(UserError, match=r"'archive/data/0' declares 64 MiB uncompressed from .* a zip bomb"):
        inputs.check_zip(p, "checkpoint", 2**30, max_ratio=64)
