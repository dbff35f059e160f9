"""Input files read safely: a regular file of a bounded size, never a FIFO, a device or a folder.

``regular_file(path, what, max_bytes)`` stats the path (following symlinks) before anything opens it,
so a FIFO never blocks and ``/dev/zero`` is never read; ``read_bytes`` opens with ``O_NONBLOCK``,
checks the open file again (``fstat``: no race with a swap of the name) and reads at most
``max_bytes``. Zip containers (torch checkpoints, ``.npz``) and ``.npy`` files are bounded by what
they declare before numpy or torch inflates them: ``check_zip`` sums the uncompressed sizes of the
central directory, ``check_npy`` compares an array header's shape with the bytes that follow it, and
both check the declared bytes against the memory available (``limits.check_memory``). ``read_text``,
``read_head`` and ``load_array`` are the readers built on them. Every refusal is a ``UserError``
naming the file and the cause (one line, exit 2). The bounds below are the stated limits.
"""

from __future__ import annotations

import contextlib
import math
import os
import stat
import zipfile
from collections.abc import Iterator
from pathlib import Path

from .errors import UserError

MiB = 2**20
GiB = 2**30
#: a calibration, split, config or other text file urdn reads whole
MAX_TEXT_BYTES = 16 * MiB
#: a velodyne ``.bin`` scan: 4 M points of 16 bytes (a KITTI HDL-64E scan is ~120 k points, 1.9 MB)
MAX_SCAN_BYTES = 64 * MiB
#: an image file (its decoded size is bounded by ``images.MAX_PIXELS`` from the header)
MAX_IMAGE_BYTES = 1 * GiB
#: what a checkpoint's members declare uncompressed, together (a ResNet-18 ``model.pt`` is 70 MB; a ``last.pt``
#: with a pose network and the optimiser's state a few times that)
MAX_CHECKPOINT_BYTES = 2 * GiB
#: what one ``.npy`` / ``.npz`` file (predictions, dense ground truth, caches) declares uncompressed
MAX_ARRAY_BYTES = 8 * GiB


def human(n: float) -> str:
    """``n`` bytes as ``"2.0 GiB"`` / ``"64 MiB"`` / ``"512 bytes"``."""
    if n >= GiB:
        return f"{n / GiB:.1f} GiB"
    if n >= MiB:
        return f"{n / MiB:.0f} MiB"
    return f"{int(n)} bytes"


def _kind(mode: int) -> str | None:
    """What a non-regular file is, for the message; None for a regular file."""
    if stat.S_ISREG(mode):
        return None
    if stat.S_ISDIR(mode):
        return "a folder"
    if stat.S_ISFIFO(mode):
        return "a FIFO (named pipe)"
    if stat.S_ISCHR(mode):
        return "a character device"
    if stat.S_ISBLK(mode):
        return "a block device"
    if stat.S_ISSOCK(mode):
        return "a socket"
    return "a special file"


def _a(what: str) -> str:
    return ("an " if what[:1].lower() in "aeiou" else "a ") + what


def _checked(st: os.stat_result, path: Path, what: str, max_bytes: int | None) -> os.stat_result:
    kind = _kind(st.st_mode)
    if kind is not None:
        raise UserError(f"is {kind}, not {_a(what)}", path)
    if max_bytes is not None and st.st_size > max_bytes:
        raise UserError(f"{human(st.st_size)} is over the {human(max_bytes)} limit of {_a(what)}", path)
    return st


def regular_file(path: str | os.PathLike, what: str, max_bytes: int | None = None) -> os.stat_result:
    """The ``os.stat`` of ``path`` when it is a regular file of at most ``max_bytes``; UserError naming
    ``what`` (e.g. "calibration file") for a missing path, a folder, a FIFO, a device, or a larger file.
    Nothing is opened: a FIFO never blocks."""
    path = Path(path)
    try:
        st = os.stat(path)
    except OSError as e:
        raise UserError(f"cannot read {what}: {e.strerror or e.__class__.__name__}", path) from None
    return _checked(st, path, what, max_bytes)


@contextlib.contextmanager
def _opened(path: Path, what: str, max_bytes: int | None) -> Iterator[int]:
    """A read-only descriptor of the regular file ``path``, checked before the open (``regular_file``) and
    on the open descriptor (``fstat``); ``O_NONBLOCK``, so a FIFO swapped in never blocks. An ``OSError``
    while it is open is a UserError naming the file."""
    regular_file(path, what, max_bytes)
    try:
        fd = os.open(path, os.O_RDONLY | os.O_NONBLOCK | getattr(os, "O_CLOEXEC", 0))
    except OSError as e:
        raise UserError(f"cannot read {what}: {e.strerror or e.__class__.__name__}", path) from None
    try:
        _checked(os.fstat(fd), path, what, max_bytes)
        yield fd
    except OSError as e:
        raise UserError(f"cannot read {what}: {e.strerror or e.__class__.__name__}", path) from None
    finally:
        os.close(fd)


def read_bytes(path: str | os.PathLike, what: str, max_bytes: int) -> bytes:
    """The bytes of the regular file ``path`` (at most ``max_bytes``, else UserError); opened with
    ``O_NONBLOCK`` and checked with ``fstat`` on the open descriptor, so a FIFO or a device swapped in
    after ``regular_file`` is refused too, never read."""
    path = Path(path)
    with _opened(path, what, max_bytes) as fd:
        chunks, total = [], 0
        while True:
            b = os.read(fd, min(MiB, max_bytes + 1 - total))
            if not b:
                break
            chunks.append(b)
            total += len(b)
            if total > max_bytes:  # it grew since the stat
                raise UserError(f"over the {human(max_bytes)} limit of {_a(what)}", path)
        return b"".join(chunks)


def read_head(path: str | os.PathLike, what: str, n: int, max_bytes: int | None = None) -> bytes:
    """The first ``n`` bytes of the regular file ``path`` (of at most ``max_bytes``); UserError as
    ``read_bytes`` (a FIFO or a device is refused, never read)."""
    path = Path(path)
    with _opened(path, what, max_bytes) as fd:
        return os.read(fd, n)


def read_text(path: str | os.PathLike, what: str, max_bytes: int = MAX_TEXT_BYTES) -> str:
    """``Path.read_text()`` (UTF-8) of a regular file of at most ``max_bytes``: a missing path raises
    ``FileNotFoundError`` (and bad UTF-8 ``UnicodeDecodeError``) as ``read_text`` would, so callers keep
    their messages; a FIFO, a device, a folder or a larger file is a UserError naming ``what``, and a
    FIFO is never opened (it would block)."""
    path = Path(path)
    _checked(os.stat(path), path, what, max_bytes)
    return read_bytes(path, what, max_bytes).decode("utf-8")


def read_text_or_fail(path: str | os.PathLike, what: str, name: str | None = None) -> str:
    """``read_text`` with a missing file, an unreadable one and bad UTF-8 as one UserError each:
    "<name> not found", "cannot read <name>: <cause>" (``name`` defaults to ``what``)."""
    name = name or what
    try:
        return read_text(path, what)
    except FileNotFoundError:
        raise UserError(f"{name} not found", Path(path)) from None
    except (OSError, UnicodeDecodeError) as e:
        raise UserError(f"cannot read {name}: {e.__class__.__name__}", Path(path)) from None


def check_zip(path: str | os.PathLike, what: str, max_bytes: int, max_ratio: float | None = None) -> int:
    """The total uncompressed size its central directory declares, when ``path`` is a zip file
    (torch checkpoint, ``.npz``) whose members, together, declare at most ``max_bytes`` and fit the
    memory available (``limits.check_memory``), and none inflates more than ``max_ratio`` times its
    compressed size (``torch.save`` stores members uncompressed: a deflated one of ratio 1000 is a
    bomb); UserError otherwise (or when it is not a readable zip). Nothing is inflated."""
    path = Path(path)
    try:
        with zipfile.ZipFile(path) as z:
            infos = z.infolist()
    except (zipfile.BadZipFile, zipfile.LargeZipFile, EOFError, ValueError, NotImplementedError, UnicodeError) as e:
        raise UserError(f"cannot read {what} (damaged zip: {e})", path) from None
    except OSError as e:
        raise UserError(f"cannot read {what}: {e.strerror or e.__class__.__name__}", path) from None
    from .limits import check_memory

    total = sum(int(i.file_size) for i in infos)
    big = max(infos, key=lambda i: i.file_size, default=None)
    if total > max_bytes:
        raise UserError(f"its members declare {human(total)} uncompressed ({big.filename!r}: {human(big.file_size)}),"
                        f" over the {human(max_bytes)} limit of {_a(what)}", path)
    for i in infos:
        if max_ratio is not None and i.file_size > max_ratio * max(i.compress_size, 1) and i.file_size > MiB:
            raise UserError(f"member {i.filename!r} declares {human(i.file_size)} uncompressed from "
                            f"{human(i.compress_size)} (over {max_ratio:g} times: a zip bomb, not {_a(what)})", path)
    if big is not None:
        check_memory(total, f"{path}: its members ({human(total)} uncompressed, declared)")
    return total


def _npy_declared(fp, path: Path, what: str) -> tuple[int, int]:
    """(declared array bytes, header length) of the ``.npy`` stream ``fp`` at its start."""
    import numpy as np

    fmt = np.lib.format
    try:
        version = fmt.read_magic(fp)
        if version == (1, 0):
            shape, _, dtype = fmt.read_array_header_1_0(fp)
        elif version in ((2, 0), (3, 0)):
            shape, _, dtype = fmt.read_array_header_2_0(fp)
        else:
            raise ValueError(f"unknown .npy version {version}")
    except (ValueError, OSError, EOFError, SyntaxError, TypeError) as e:
        raise UserError(f"cannot read {what} (.npy header: {str(e).splitlines()[0][:120] if str(e) else e})",
                        path) from None
    if dtype.hasobject:
        raise UserError(f"holds Python objects, not numbers (refused: {_a(what)} holds plain arrays)", path)
    return math.prod(int(s) for s in shape) * int(dtype.itemsize), int(fp.tell())


def check_npy(path: str | os.PathLike, what: str, max_bytes: int) -> None:
    """UserError unless ``path`` is a regular ``.npy`` file whose header declares at most ``max_bytes``
    and no more than the bytes that follow it (a header claiming a huge shape over a few bytes)."""
    path = Path(path)
    st = regular_file(path, what, None)
    with open(path, "rb") as f:
        nbytes, head = _npy_declared(f, path, what)
    _bound_array(nbytes, st.st_size - head, path, what, max_bytes)


def check_npz(path: str | os.PathLike, what: str, max_bytes: int) -> None:
    """``check_zip``, then every member's ``.npy`` header against that member's declared size."""
    path = Path(path)
    regular_file(path, what, None)
    check_zip(path, what, max_bytes)
    try:
        with zipfile.ZipFile(path) as z:
            for info in z.infolist():
                if not info.filename.endswith(".npy"):
                    continue
                with z.open(info) as f:
                    nbytes, head = _npy_declared(f, path, what)
                _bound_array(nbytes, info.file_size - head, path, what, max_bytes, info.filename)
    except (zipfile.BadZipFile, EOFError, ValueError, NotImplementedError, OSError) as e:
        raise UserError(f"cannot read {what} (damaged zip: {e})", path) from None


def _bound_array(nbytes: int, available: int, path: Path, what: str, max_bytes: int, member: str = "") -> None:
    from .limits import check_memory

    at = f"{member!r} " if member else ""
    if nbytes > max_bytes:
        raise UserError(f"its array {at}declares {human(nbytes)}, over the {human(max_bytes)} limit of "
                        f"{_a(what)}", path)
    if nbytes > max(available, 0):
        raise UserError(f"cannot read {what}: its array {at}declares {human(nbytes)} but only "
                        f"{human(max(available, 0))} follow its header (truncated or forged)", path)
    check_memory(nbytes, f"{path}: its array {at}({human(nbytes)} declared)")


def load_array(path: str | os.PathLike, what: str, max_bytes: int = MAX_ARRAY_BYTES):
    """``np.load(path, allow_pickle=False)`` of a ``.npy`` or ``.npz`` file after ``check_npy`` /
    ``check_npz`` (chosen by the file's first bytes): a regular file whose arrays declare at most
    ``max_bytes`` and no more than the file holds. UserError naming ``path`` otherwise."""
    import numpy as np

    path = Path(path)
    regular_file(path, what, None)
    with open(path, "rb") as f:
        magic = f.read(4)
    if magic.startswith(b"PK"):
        check_npz(path, what, max_bytes)
    else:
        check_npy(path, what, max_bytes)
    try:
        return np.load(path, allow_pickle=False)
    except (OSError, ValueError, EOFError, zipfile.BadZipFile) as e:
        raise UserError(f"cannot read {what}: {str(e).splitlines()[0] if str(e) else type(e).__name__}", path) from None
