"""Read only what was named: the checks an HDF5 file passes before any of its data is read.

HDF5 can make a small file read other files, or declare far more than it holds:

- a dataset's raw storage may live in *external* files, ``dset.external``: any file of the system,
  or a FIFO;
- a *virtual* dataset maps other files' datasets;
- an ``ExternalLink`` opens another file, and a soft link may lead to one;
- an unknown filter makes the library load a plugin;
- a chunked dataset of a few kilobytes may declare gigabytes.

Every reader of an HDF5 file in urdn opens it and calls ``check_file``, which reads no data. Today
that reader is the ray tables', ``lut/store.py``. It then reads each dataset through ``dataset``:
kind, dtype, shape, chunk size, storage. It reads each attribute through ``attr``: element count and
bytes. So all of the above is refused with one ``UserError`` line, naming the file and the member,
before a byte of data is read.

``check_file`` refuses:

- more than ``MAX_LINKS`` members;
- any soft or external link. The schemas urdn writes hold none: a table is one self-contained file;
- any dataset with external raw storage, any virtual one, and any with a filter outside
  ``SAFE_FILTERS``. The safe filters are shuffle and fletcher32: their output is the chunk's own size;
- compression. HDF5's deflate and h5py's lzf grow their output buffer until the stream ends. So a
  1 MB chunk declared 786 KB inflates to 1 GiB and more before the size mismatch is noticed. Measured:
  a read under a 1.2 GiB address-space cap fails at the cap. urdn writes its tables uncompressed.

The caller bounds the file's own size by ``check_size`` before opening it. That also bounds what
variable-length attributes, i.e. strings, can hold: they are stored whole in the file.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import numpy as np

from ..errors import UserError

#: most links a file may hold before the walk stops (a table of n scales holds 3n)
MAX_LINKS = 1000
#: HDF5 filter ids allowed: shuffle (2) and fletcher32 (3), built in, output the chunk's own size
SAFE_FILTERS = frozenset({2, 3})
#: names of the filters refused as compression (any other id would make HDF5 load a plugin)
COMPRESSION = {1: "deflate", 4: "szip", 5: "nbit", 6: "scaleoffset", 32000: "lzf"}
#: largest fixed-size attribute read (bytes); variable-length ones are bounded by the file's size
MAX_ATTR_BYTES = 1 << 16
#: longest text attribute (characters) kept: an embedded calibration is a few KB
MAX_TEXT_CHARS = 1 << 20
#: a chunk may be larger than its dataset (unlimited dimensions) only up to this many bytes
MAX_CHUNK_SLACK_BYTES = 1 << 22


def check_size(path: Path, max_bytes: int, what: str) -> None:
    """UserError when ``path`` is not a regular file, or is larger than ``max_bytes``. Stat only: nothing is opened.

    ``what`` names the kind of file, for the message.
    """
    try:
        st = path.stat()
    except OSError as e:
        raise UserError(f"cannot read {what}: {e.strerror or e}", path) from None
    import stat

    if not stat.S_ISREG(st.st_mode):
        raise UserError(f"{what} must be a regular file", path)
    if st.st_size > max_bytes:
        raise UserError(f"{what} is {st.st_size} bytes, over the limit of {max_bytes}", path)


def check_file(f: Any, path: Path) -> None:
    """Walk every link of the open h5py file ``f`` and refuse what reads outside it. Links are not followed.

    The module docstring lists what is refused. Reads metadata only.
    """
    import h5py

    problems: list[str] = []
    count = [0]

    def visit(name: str, link: Any) -> bool | None:
        count[0] += 1
        if count[0] > MAX_LINKS:
            problems.append(f"holds more than {MAX_LINKS} members")
            return True
        if isinstance(link, h5py.ExternalLink):
            problems.append(f"{name} is an external link to {link.filename}:{link.path} "
                            "(a table is one self-contained file)")
            return True
        if isinstance(link, h5py.SoftLink):
            problems.append(f"{name} is a soft link to {link.path} (a table holds no links)")
            return True
        obj = f.get(name)
        if isinstance(obj, h5py.Dataset):
            problem = storage_problem(obj)
            if problem is not None:
                problems.append(f"{name} {problem}")
                return True
        return None

    f.visititems_links(visit)
    if problems:
        raise UserError(f"refused: {problems[0]}", path)


def storage_problem(ds: Any) -> str | None:
    """Why dataset ``ds``'s data would come from outside its file or through a plugin; None when it would not."""
    if ds.is_virtual:
        return "is a virtual dataset (its data lives in other files)"
    if ds.external:
        files = ", ".join(str(e[0]) for e in ds.external)
        return f"has external raw storage in {files} (urdn reads only the file named)"
    plist = ds.id.get_create_plist()
    for i in range(plist.get_nfilters()):
        fid = int(plist.get_filter(i)[0])
        if fid in COMPRESSION:
            return (f"is compressed ({COMPRESSION[fid]}: it could inflate without bound; "
                    "urdn reads tables stored uncompressed, as it writes them)")
        if fid not in SAFE_FILTERS:
            return f"uses HDF5 filter {fid}, which would load a plugin"
    return None


def dataset(group: Any, name: str, shape: tuple[int, ...], dtype: np.dtype | type, path: Path,
            where: str | None = None) -> np.ndarray:
    """Read ``group[name]`` after checks; returns the array. UserError naming ``where``, by default ``name``.

    The checks: it is a dataset of exactly ``dtype`` and ``shape``. Its chunks are not larger than itself
    plus ``MAX_CHUNK_SLACK_BYTES``. Its storage is the file's own.
    """
    import h5py

    where = where or name
    obj = group.get(name, getlink=True)
    if obj is None:
        raise UserError(f"dataset {where} is missing", path)
    if not isinstance(obj, h5py.HardLink):
        raise UserError(f"refused: {where} is a link, not a dataset", path)
    ds = group.get(name)
    if not isinstance(ds, h5py.Dataset):
        kind = "a group" if isinstance(ds, h5py.Group) else type(ds).__name__
        raise UserError(f"{where} must be a dataset, got {kind}", path)
    want = np.dtype(dtype)
    if ds.dtype != want or tuple(ds.shape) != tuple(shape):
        raise UserError(f"{where} must be {want} {tuple(shape)}, got {ds.dtype} {tuple(ds.shape)}", path)
    problem = storage_problem(ds)
    if problem is not None:
        raise UserError(f"refused: {where} {problem}", path)
    if ds.chunks is not None:
        chunk_bytes = math.prod(ds.chunks) * want.itemsize
        if chunk_bytes > math.prod(shape) * want.itemsize + MAX_CHUNK_SLACK_BYTES:
            raise UserError(f"{where} declares chunks of {chunk_bytes} bytes, larger than the dataset", path)
    return ds[()]


def attr(obj: Any, name: str, path: Path, max_elems: int = 16, where: str | None = None) -> Any:
    """Attribute ``name`` of ``obj`` after checks; None when absent.

    It must hold at most ``max_elems`` elements. When of fixed size, it must hold at most
    ``MAX_ATTR_BYTES``. Bytes are decoded as UTF-8. A text longer than ``MAX_TEXT_CHARS`` is refused before
    anything parses it.
    """
    if name not in obj.attrs:
        return None
    where = where or name
    aid = obj.attrs.get_id(name)
    n = math.prod(aid.shape) if aid.shape else 1
    if n > max_elems:
        raise UserError(f"attribute {where!r} holds {n} elements, expected at most {max_elems}", path)
    if aid.get_storage_size() > MAX_ATTR_BYTES and aid.dtype.kind != "O":
        raise UserError(f"attribute {where!r} holds {aid.get_storage_size()} bytes, over {MAX_ATTR_BYTES}", path)
    v = obj.attrs[name]
    if isinstance(v, bytes):
        v = v.decode("utf-8")
    if isinstance(v, str) and len(v) > MAX_TEXT_CHARS:
        raise UserError(f"attribute {where!r} holds {len(v)} characters, over {MAX_TEXT_CHARS}", path)
    return v
