"""Atomic file writing, stale temporaries, and the output guard.

Every output is written to a temporary name beside the target, ``.<stem>.tmp-<pid>-<token><suffix>``
(``temporary_stem``: within NAME_MAX for any name), and renamed onto it on success, so a killed or
failed write never leaves a truncated file under the real name; a failed write names the user's path
and the cause (``write_failure``). The temporary is created with mode ``0o666`` filtered by the umask
(as ``open`` would), not ``mkstemp``'s 0600. Because the writer's pid is in the name, a later write to
the same target removes the temporaries of processes that no longer exist (``remove_stale``).

``refuse_overwrite(outputs, inputs)``: every command's outputs pass through it before work starts; an
output that is an input (or another output), however spelled, is a UserError. ``new_folder``: an
output folder that a failed command made is removed again.
"""

from __future__ import annotations

import contextlib
import errno
import hashlib
import os
import re
import secrets
import shutil
from collections.abc import Iterator
from pathlib import Path

from .errors import UserError

_STALE = re.compile(r"\.(?:tmp|partial)-(\d+)(?:-|$)")


def pid_alive(pid: int) -> bool:
    """True when a process ``pid`` exists on this machine (ours or another user's)."""
    if pid <= 0:
        return False
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True


NAME_MAX = 255  # bytes in one file name (Linux, macOS)
_STEM_MAX = 200  # bytes of the target's name kept in its temporaries' names (the rest: a hash)
_SUFFIX_MAX = 16


def temporary_stem(name: str) -> str:
    """The part of a temporary's name that stands for the target ``name``: ``name`` itself, or, when its
    UTF-8 form is longer than 200 bytes, its first 180 bytes and ``~`` and 8 hex digits of its sha256, so
    that ``.<stem>.tmp-<pid>-<token><suffix>`` stays within NAME_MAX (255 bytes) for any name that fits."""
    raw = os.fsencode(name)
    if len(raw) <= _STEM_MAX:
        return name
    return os.fsdecode(raw[:180]) + "~" + hashlib.sha256(raw).hexdigest()[:8]


def temporary_name(path: Path, suffix: str = ".tmp", kind: str = "tmp") -> Path:
    """``<folder>/.<stem>.<kind>-<pid>-<token><suffix>``: a fresh temporary beside ``path`` (``stem``:
    ``temporary_stem``; a ``suffix`` over 16 characters becomes ``.tmp``)."""
    suffix = suffix if len(os.fsencode(suffix)) <= _SUFFIX_MAX else ".tmp"
    return path.parent / f".{temporary_stem(path.name)}.{kind}-{os.getpid()}-{secrets.token_hex(4)}{suffix}"


def remove_stale(path: str | os.PathLike) -> list[Path]:
    """Remove the temporaries of ``path`` (files ``.<name>.tmp-PID-*`` and folders
    ``.<name>.partial-PID*``) whose process ``PID`` is gone; returns what was removed."""
    path = Path(path)
    removed: list[Path] = []
    if not path.parent.is_dir():
        return removed
    stem = temporary_stem(path.name)
    prefix = f".{stem}."
    for p in path.parent.glob(f".{glob_escape(stem)}.*"):
        m = _STALE.match(p.name[len(prefix) - 1:])
        if not m or pid_alive(int(m.group(1))):
            continue
        with contextlib.suppress(OSError):
            if p.is_dir() and not p.is_symlink():
                shutil.rmtree(p)
            else:
                p.unlink()
            removed.append(p)
    return removed


def remove_stale_in(folder: str | os.PathLike) -> list[Path]:
    """``remove_stale`` for every temporary in ``folder`` (not below it): what a killed writer left."""
    folder = Path(folder)
    removed: list[Path] = []
    if not folder.is_dir():
        return removed
    targets = set()
    for p in folder.glob(".*"):
        m = re.match(r"\.(.+?)\.(?:tmp|partial)-\d+(?:-|$)", p.name)
        if m:
            targets.add(m.group(1))
    for name in sorted(targets):
        removed += remove_stale(folder / name)
    return removed


def glob_escape(name: str) -> str:
    return re.sub(r"([*?\[])", r"[\1]", name)


def _create(tmp: Path) -> None:
    fd = os.open(tmp, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o666)
    os.close(fd)


@contextlib.contextmanager
def atomic_path(path: str | os.PathLike, suffix: str | None = None) -> Iterator[Path]:
    """Yield a temporary path in the target's folder; on success rename it onto ``path``.

    On any exception the temporary file is removed and ``path`` is left untouched; an OSError
    raised while writing names ``path``, never the temporary, and the cause (``write_failure``); so does
    a library's RuntimeError (torch's "PytorchStreamWriter failed", h5py's) when the disk is full or the
    file-size limit was reached. Stale temporaries of ``path`` left by killed processes are removed first.
    """
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    remove_stale(path)
    tmp = temporary_name(path, suffix or ".tmp")
    try:
        _create(tmp)
        yield tmp
        os.replace(tmp, path)
    except BaseException as e:
        try:
            written = os.stat(tmp).st_size
        except OSError:
            written = 0
        with contextlib.suppress(FileNotFoundError):
            tmp.unlink()
        if isinstance(e, OSError):
            raise write_failure(e, path, tmp, written) from None
        if (isinstance(e, RuntimeError) and (written > 0 or "writ" in str(e).lower())
                and limit_reached(path, written) is not None):
            raise write_failure(e, path, tmp, written) from None
        raise


def file_size_limit() -> int | None:
    """The soft RLIMIT_FSIZE in bytes (``ulimit -f``), None when unlimited."""
    import resource

    soft = resource.getrlimit(resource.RLIMIT_FSIZE)[0]
    return None if soft == resource.RLIM_INFINITY else int(soft)


def limit_reached(path: Path, written: int | None = 0) -> str | None:
    """Why a write under ``path`` stopped, when a limit explains it: "no space left on device" (under
    1 MiB free where ``path`` lives) or "file too large: the file-size limit (ulimit -f) is N bytes" (a
    temporary that reached it; ``written`` None: a file of unknown size, under any finite limit); None
    otherwise."""
    limit = file_size_limit()
    if limit is not None and (written is None or written >= limit):
        return f"file too large: the file-size limit (ulimit -f) is {limit} bytes"
    folder = Path(path).parent
    while not folder.exists() and folder != folder.parent:
        folder = folder.parent
    try:
        if shutil.disk_usage(folder).free < 2**20:
            return "no space left on device"
    except OSError:
        pass
    return None


_CAUSES = {errno.ENOSPC: "no space left on device", errno.EDQUOT: "disk quota exceeded",
           errno.EFBIG: "file too large", errno.EACCES: "permission denied", errno.EROFS: "read-only file system",
           errno.EPERM: "operation not permitted", errno.ENAMETOOLONG: "file name too long"}


_SHORT = re.compile(r"\d+ requested and \d+ written")  # numpy's tofile/save on a short write


def write_failure(e: BaseException, path: Path, tmp: Path | None = None, written: int | None = 0) -> OSError:
    """The OSError to report for ``e`` raised while writing ``path`` (a file, through the temporary ``tmp``,
    of which ``written`` bytes were written; or a folder being filled, ``written`` None):
    ``filename`` is the user's path, never the temporary; ``strerror`` the cause ("cannot write: no space
    left on device", "cannot write: file too large: the file-size limit (ulimit -f) is N bytes", ...)."""
    code = getattr(e, "errno", None)
    short = code is None and bool(_SHORT.search(str(e)))
    limit = limit_reached(path, None if short or code == errno.EFBIG else written)
    if code in _CAUSES:
        cause = _CAUSES[code]
        if code == errno.EFBIG and limit is not None:
            cause = limit
    elif limit is not None:  # a short write (numpy's "N requested and M written"), torch's or h5py's
        cause = limit
        code = errno.EFBIG if limit.startswith("file too large") else errno.ENOSPC
    elif short:
        cause = f"only part was written ({e}): is the disk full?"
    else:
        cause = str(getattr(e, "strerror", None) or e)
    if tmp is not None:
        cause = cause.replace(str(tmp), str(path)).replace(tmp.name, Path(path).name)
    text = cause if cause.startswith("cannot write") else f"cannot write: {cause}"
    out = OSError(code, text, str(path)) if code is not None else OSError(text)
    out.filename, out.strerror = str(path), text
    return out


@contextlib.contextmanager
def new_folder(path: str | os.PathLike) -> Iterator[Path]:
    """Create the folder ``path`` (and its missing parents) for the body of a ``with``; when the body
    raises, remove the folders this created that are still empty (the deepest first), so a command that
    fails leaves no empty output folder behind. Folders that existed before are never removed."""
    path = Path(path)
    missing = []
    p = path
    while not os.path.lexists(p) and p != p.parent:
        missing.append(p)
        p = p.parent
    path.mkdir(parents=True, exist_ok=True)
    try:
        yield path
    except BaseException:
        for d in missing:
            try:
                d.rmdir()
            except OSError:
                break  # not empty (another writer's files): keep it and what is above it
        raise


def write_text_atomic(path: str | os.PathLike, text: str) -> Path:
    """Write ``text`` to ``path`` atomically; returns the path."""
    with atomic_path(path) as tmp:
        tmp.write_text(text)
    return Path(path)


# ----- never write over an input -----

PathLike = str | os.PathLike


def file_key(path: PathLike) -> tuple:
    """What identifies the file ``path`` names, whatever its spelling: ``("inode", st_dev, st_ino)`` when it
    exists (``os.stat`` follows symlinks, and hard links share an inode), else ``("path", realpath)``."""
    try:
        st = os.stat(path)
    except (OSError, ValueError):
        try:
            return ("path", os.path.realpath(path))
        except (OSError, ValueError):
            return ("path", os.path.abspath(path))
    return ("inode", st.st_dev, st.st_ino)


def same_file(a: PathLike, b: PathLike) -> bool:
    """True when ``a`` and ``b`` name one file: the same device and inode when both exist, the same
    ``realpath`` otherwise (``file_key``)."""
    return file_key(a) == file_key(b)


def _pairs(items) -> list[tuple[str, Path]]:
    pairs = items.items() if hasattr(items, "items") else items
    return [(str(label), Path(p)) for label, p in pairs if p is not None]


def refuse_overwrite(outputs, inputs) -> None:
    """Refuse, before any work starts, an output that is one of the command's inputs.

    ``outputs``, ``inputs``: mappings (or iterables of pairs) ``label -> path`` (the label names the
    option, e.g. ``"--plot"``; None paths are skipped). UserError naming the output when it resolves to the
    same file as an input (``file_key``: relative, absolute, ``..``, symlink or hard link spellings), or
    as another output (the second write would replace the first). One ``os.stat`` per path."""
    seen: dict[tuple, tuple[str, Path]] = {}
    for label, src in _pairs(inputs):
        seen.setdefault(file_key(src), (label, src))
    wrote: dict[tuple, str] = {}
    for label, out in _pairs(outputs):
        key = file_key(out)
        if key in seen:
            in_label, src = seen[key]
            raise UserError(f"{label} is the input {in_label} ({src}); urdn never writes over an input: "
                            "choose another output", out)
        if key in wrote:
            raise UserError(f"{label} and {wrote[key]} are the same file; give each output its own path", out)
        wrote[key] = label
