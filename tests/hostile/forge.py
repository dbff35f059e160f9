"""Builders of hostile files that declare far more than they hold, each made in milliseconds.

A deflate stream of ``n`` zero bytes is one compressed 1 MiB block repeated (``Z_FULL_FLUSH`` resets
the compressor, so every flushed block of the same input is the same bytes): a 20000² PNG of zeros,
a 1.9 GB zip member from 1.9 MB, without compressing gigabytes. ``test_forge.py`` checks the streams
inflate to what they declare.
"""

from __future__ import annotations

import io
import struct
import zlib
from pathlib import Path

import numpy as np

CHUNK = 1 << 20


def zeros_deflate(n: int, prefix: bytes = b"") -> bytes:
    """A raw deflate stream (zip method 8) of ``prefix`` followed by ``n`` zero bytes."""
    c = zlib.compressobj(9, zlib.DEFLATED, -15)
    head = c.compress(prefix) + c.flush(zlib.Z_FULL_FLUSH) if prefix else b""
    k, rest = divmod(n, CHUNK)
    block = c.compress(bytes(CHUNK)) + c.flush(zlib.Z_FULL_FLUSH) if k else b""
    if k:
        assert c.compress(bytes(CHUNK)) + c.flush(zlib.Z_FULL_FLUSH) == block  # the repeat is exact
    return head + block * k + c.compress(bytes(rest)) + c.flush()


def zero_png(path: Path, width: int, height: int) -> Path:
    """An 8-bit grey PNG of ``width`` x ``height`` zeros (about 1/1000 of its pixel count in bytes)."""
    n = (width + 1) * height  # a filter byte (0) and the row's zeros
    adler = ((n % 65521) << 16) | 1  # Adler-32 of n zero bytes
    z = b"\x78\xda" + zeros_deflate(n) + struct.pack(">I", adler)

    def chunk(kind: bytes, data: bytes) -> bytes:
        return struct.pack(">I", len(data)) + kind + data + struct.pack(">I", zlib.crc32(kind + data))

    ihdr = struct.pack(">IIBBBBB", width, height, 8, 0, 0, 0, 0)
    path.write_bytes(b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", ihdr) + chunk(b"IDAT", z) + chunk(b"IEND", b""))
    return path


def forged_jpeg(path: Path, width: int, height: int) -> Path:
    """A 16x16 JPEG whose frame header (SOF0) claims ``width`` x ``height``."""
    import cv2

    ok, buf = cv2.imencode(".jpg", np.full((16, 16, 3), 90, np.uint8))
    data = bytearray(buf.tobytes())
    i = data.find(b"\xff\xc0")
    struct.pack_into(">HH", data, i + 5, height, width)
    path.write_bytes(bytes(data))
    return path


def write_zip(path: Path, members: list[tuple[str, bytes, int, int, int]]) -> Path:
    """A zip of ``(name, payload, method, declared uncompressed size, crc)`` members, written by hand so
    that a member may declare what its payload does not hold."""
    out, central = bytearray(), bytearray()
    for name, payload, method, declared, crc in members:
        n = name.encode()
        off = len(out)
        out += struct.pack("<IHHHHHIIIHH", 0x04034B50, 20, 0, method, 0, 0x21, crc, len(payload), declared,
                           len(n), 0) + n + payload
        central += struct.pack("<IHHHHHHIIIHHHHHII", 0x02014B50, 20, 20, 0, method, 0, 0x21, crc, len(payload),
                               declared, len(n), 0, 0, 0, 0, 0, off) + n
    eocd = struct.pack("<IHHHHIIH", 0x06054B50, 0, 0, len(members), len(members), len(central), len(out), 0)
    path.write_bytes(bytes(out + central + eocd))
    return path


def npy_header(shape: tuple[int, ...], descr: str = "<f4") -> bytes:
    """The ``.npy`` header (version 1.0) of an array of ``shape``."""
    buf = io.BytesIO()
    np.lib.format.write_array_header_1_0(buf, {"descr": descr, "fortran_order": False, "shape": tuple(shape)})
    return buf.getvalue()


def bomb_member(name: str, declared: int, prefix: bytes = b"") -> tuple[str, bytes, int, int, int]:
    """A deflated member of ``prefix`` and zeros that inflates to ``declared`` bytes (CRC not computed)."""
    return name, zeros_deflate(declared - len(prefix), prefix), 8, declared, 0


def forged_avi(path: Path, width: int, height: int) -> Path:
    """A 3-frame 16x16 MJPEG AVI whose headers (avih, strf, each frame's SOF0) claim ``width`` x ``height``."""
    import cv2

    small = path.with_name(path.stem + ".small.avi")
    w = cv2.VideoWriter(str(small), cv2.VideoWriter_fourcc(*"MJPG"), 10, (16, 16))
    for i in range(3):
        w.write(np.full((16, 16, 3), 80 + 10 * i, np.uint8))
    w.release()
    d = bytearray(small.read_bytes())
    small.unlink()
    i = d.find(b"avih")
    struct.pack_into("<II", d, i + 8 + 32, width, height)
    j = d.find(b"strf")
    struct.pack_into("<ii", d, j + 8 + 4, width, height)
    k = d.find(b"\xff\xc0")
    while k >= 0:
        struct.pack_into(">HH", d, k + 5, height, width)
        k = d.find(b"\xff\xc0", k + 2)
    path.write_bytes(bytes(d))
    return path
