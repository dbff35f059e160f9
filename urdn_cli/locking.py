"""One writer at a time: an OS lock (``fcntl.flock``) on a sibling lock file ``.<name>.lock``.

``exclusive(target, what)`` holds the lock for the body of a ``with``; a second process asking for
the same target gets a ``UserError`` (exit 2) naming the holder, whose pid and command line are
written into the lock file. The kernel drops the lock when its holder dies (SIGKILL included), so a
stale lock file never blocks; the holder removes the lock file when it is done.
"""

from __future__ import annotations

import contextlib
import fcntl
import os
import shlex
import sys
import time
from collections.abc import Iterator
from pathlib import Path

from .errors import UserError
from .fsutil import new_folder, temporary_stem


def lock_path(target: str | os.PathLike) -> Path:
    """The lock file of ``target``: ``<folder>/.<name>.lock`` of its resolved path (beside it, so folders
    renamed into place are covered too). Keyed by ``realpath``: ``runs/alias`` (a symlink to ``runs/cc``),
    ``runs/x/../cc`` and ``runs/cc`` share one lock."""
    target = Path(os.path.realpath(target))  # "." and "runs/tiny/" have a name and a parent too
    return target.parent / f".{temporary_stem(target.name)}.lock"  # within NAME_MAX for a long name


def _holder(fd: int) -> str:
    try:
        os.lseek(fd, 0, os.SEEK_SET)
        text = os.read(fd, 512).decode("utf-8", "replace").strip()
    except OSError:
        text = ""
    return text.splitlines()[0] if text else "a process that has not written its name yet"


def _describe() -> str:
    cmd = shlex.join([Path(sys.argv[0]).name, *sys.argv[1:]]) if sys.argv and sys.argv[0] else "python"
    return f"pid {os.getpid()}: {cmd[:300]}"


@contextlib.contextmanager
def exclusive(target: str | os.PathLike, what: str = "output", wait: float = 0.0) -> Iterator[Path]:
    """Hold the lock of ``target`` (a file or folder path) for the body; yields the lock file.

    ``wait`` seconds: how long to wait for a holder to finish before giving up (0: give up at once).
    UserError naming ``target`` and the holder when it is held. Folders made for the lock file are
    removed again when the body fails and leaves them empty (``fsutil.new_folder``): a refused run into
    ``runs/x`` leaves no ``runs/``.
    """
    with new_folder(lock_path(target).parent):
        with _exclusive(Path(target), what, wait) as lp:
            yield lp


@contextlib.contextmanager
def _exclusive(target: Path, what: str, wait: float) -> Iterator[Path]:
    lp = lock_path(target)
    deadline = time.monotonic() + wait
    while True:
        fd = os.open(lp, os.O_RDWR | os.O_CREAT, 0o666)
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            holder = _holder(fd)
            os.close(fd)
            if time.monotonic() < deadline:
                time.sleep(0.1)
                continue
            raise UserError(f"another urdn process is writing this {what} ({holder}); wait for it to "
                            "finish, or choose another output", target) from None
        try:  # the previous holder may have removed the file between our open and flock: retry
            same = os.stat(lp).st_ino == os.fstat(fd).st_ino
        except FileNotFoundError:
            same = False
        if same:
            break
        os.close(fd)
    try:
        os.ftruncate(fd, 0)
        os.write(fd, (_describe() + "\n").encode("utf-8", "backslashreplace"))  # argv may hold non-UTF-8 bytes
        yield lp
    finally:
        with contextlib.suppress(FileNotFoundError):
            os.unlink(lp)
        os.close(fd)
