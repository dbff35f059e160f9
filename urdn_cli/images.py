"""Image files read header first: the size is checked before a single pixel is decoded.

``header(data)`` is a small pure reader of the dimensions a PNG, JPEG, BMP, PNM (PPM/PGM) or TIFF file
declares; ``read_image(path, flags)`` reads the file (a regular file, ``inputs.read_bytes``), bounds
the declared size (``limits.MAX_SIDE`` px a side, ``MAX_PIXELS`` in all), refuses a truncated file (a
JPEG without its end-of-image marker after the scan, which OpenCV would decode grey with a warning on
stderr; a PNG without its ``IEND`` chunk) and only then hands the bytes to ``cv2.imdecode``.
Every image urdn reads (training frames and masks, predict's inputs, KITTI's depth PNGs) goes through it.
"""

from __future__ import annotations

import struct
from pathlib import Path

import numpy as np

from .errors import UserError
from .limits import MAX_SIDE

#: the most pixels an image may declare: 16384 x 8192 (0.4 GB as 8-bit RGB once decoded)
MAX_PIXELS = 2**27

_SOF = {0xC0, 0xC1, 0xC2, 0xC3, 0xC5, 0xC6, 0xC7, 0xC9, 0xCA, 0xCB, 0xCD, 0xCE, 0xCF}


def header(data: bytes) -> tuple[str, int, int] | None:
    """(format, width, height) from the first bytes of an image file; None when the format is not one
    of png, jpeg, bmp, pnm, tiff or its header is damaged. Pure: nothing is decoded."""
    try:
        if data[:8] == b"\x89PNG\r\n\x1a\n" and data[12:16] == b"IHDR":
            w, h = struct.unpack(">II", data[16:24])
            return "png", w, h
        if data[:2] == b"\xff\xd8":
            return _jpeg(data)
        if data[:2] == b"BM":
            w, h = struct.unpack("<ii", data[18:26])
            return "bmp", abs(w), abs(h)
        if data[:1] == b"P" and data[1:2] in b"123456":
            return _pnm(data)
        if data[:4] in (b"II*\x00", b"MM\x00*"):
            return _tiff(data)
    except (struct.error, ValueError, IndexError):
        return None
    return None


def _segments(data: bytes):
    """(marker, offset) of a JPEG's top-level marker segments, up to and including its first scan (SOS):
    lengths are followed, so a thumbnail inside an APP1 (EXIF) segment is skipped whole."""
    i, n = 2, len(data)
    while i + 4 <= n:
        if data[i] != 0xFF:
            return
        marker = data[i + 1]
        if marker == 0xFF:  # fill byte
            i += 1
            continue
        if marker in (0x01, *range(0xD0, 0xD8)):  # standalone markers
            i += 2
            continue
        yield marker, i
        (length,) = struct.unpack(">H", data[i + 2:i + 4])
        if marker == 0xDA or length < 2:
            return
        i += 2 + length


def _jpeg(data: bytes) -> tuple[str, int, int] | None:
    """The height and width of the first start-of-frame segment (before any scan)."""
    for marker, i in _segments(data):
        if marker in _SOF:
            h, w = struct.unpack(">HH", data[i + 5:i + 9])
            return "jpeg", w, h
        if marker == 0xDA:
            return None
    return None


def _pnm(data: bytes) -> tuple[str, int, int] | None:
    fields: list[bytes] = []
    for line in data[2:512].split(b"\n"):
        fields += line.split(b"#")[0].split()
        if len(fields) >= 2:
            return "pnm", int(fields[0]), int(fields[1])
    return None


def _tiff(data: bytes) -> tuple[str, int, int] | None:
    end = "<" if data[:2] == b"II" else ">"
    (ifd,) = struct.unpack(end + "I", data[4:8])
    (count,) = struct.unpack(end + "H", data[ifd:ifd + 2])
    got: dict[int, int] = {}
    for k in range(min(count, 4096)):
        tag, typ, _, raw = struct.unpack(end + "HHI4s", data[ifd + 2 + 12 * k:ifd + 14 + 12 * k])
        if tag in (256, 257):
            got[tag] = struct.unpack(end + ("H" if typ == 3 else "I"), raw[:2 if typ == 3 else 4])[0]
    return ("tiff", got[256], got[257]) if len(got) == 2 else None


def complete(fmt: str, data: bytes) -> bool:
    """False for a file cut short: a JPEG with no end-of-image marker after its first top-level scan
    (``0xFFD9`` cannot occur inside entropy-coded data, where a 0xFF byte is stuffed; an EXIF thumbnail's
    own markers are skipped with its segment), a PNG without ``IEND``."""
    if fmt == "jpeg":
        sos = next((i for marker, i in _segments(data) if marker == 0xDA), -1)  # the image's, not a thumbnail's
        return sos >= 0 and data.find(b"\xff\xd9", sos + 2) >= 0
    if fmt == "png":
        return data.rfind(b"IEND") > 33
    return True


def check_size(w: int, h: int, path: Path | str, what: str = "image") -> None:
    """UserError unless ``w`` x ``h`` is within ``MAX_SIDE`` a side and ``MAX_PIXELS`` in all."""
    if not (0 < w <= MAX_SIDE and 0 < h <= MAX_SIDE):
        raise UserError(f"{what} declares {w}x{h} px, outside the limit of 1..{MAX_SIDE} px a side "
                        "(refused before decoding)", path)
    if w * h > MAX_PIXELS:
        raise UserError(f"{what} declares {w}x{h} = {w * h} px, over the limit of {MAX_PIXELS} px "
                        "(refused before decoding)", path)


def probe(path: str | Path, what: str = "image") -> tuple[bytes, tuple[int, int], str]:
    """(file bytes, (width, height) from the header, format) of an image file whose declared size is
    within the bounds and which is complete; UserError naming ``path`` otherwise. Nothing is decoded."""
    from .inputs import MAX_IMAGE_BYTES, read_bytes

    path = Path(path)
    data = read_bytes(path, what, MAX_IMAGE_BYTES)
    head = header(data)
    if head is None:
        raise UserError(f"cannot decode {what} (corrupt, or not a PNG, JPEG, BMP, PNM or TIFF image)", path)
    fmt, w, h = head
    check_size(w, h, path, what)
    if not complete(fmt, data):
        raise UserError(f"cannot decode {what}: the {fmt.upper()} file is truncated (no end marker)", path)
    return data, (w, h), fmt


def image_size(path: str | Path, what: str = "image") -> tuple[int, int]:
    """(width, height) from the header of an image file (its first MiB is read, no pixel decoded), bounded
    as ``probe`` bounds it; UserError naming ``path`` for a special file or an unknown or damaged header."""
    from .inputs import MAX_IMAGE_BYTES, read_head

    path = Path(path)
    head = header(read_head(path, what, 1 << 20, MAX_IMAGE_BYTES))
    if head is None:
        raise UserError(f"cannot decode {what} (corrupt, or not a PNG, JPEG, BMP, PNM or TIFF image)", path)
    check_size(head[1], head[2], path, what)
    return head[1], head[2]


def decode(data: bytes, flags: int, path: str | Path, what: str = "image") -> np.ndarray:
    """``cv2.imdecode`` of bytes that ``probe`` accepted; UserError naming ``path`` when OpenCV cannot."""
    import cv2

    img = cv2.imdecode(np.frombuffer(data, np.uint8), flags)
    if img is None:
        raise UserError(f"cannot decode {what} (corrupt or not an image)", path)
    return img


def read_image(path: str | Path, flags: int, what: str = "image") -> np.ndarray:
    """``cv2.imread(path, flags)`` with the checks of ``probe`` first (see the module docstring)."""
    data, _, _ = probe(path, what)
    return decode(data, flags, path, what)
