"""A manifest beside a rendered dataset, ``ROOT/urdn-synth.json``: its rendering options and every file's size.

A later run such as ``urdn demo`` can then reuse the data. It first checks that the data is whole and
was rendered with the options it wants.

Schema, a JSON object:

- ``format``: 1;
- ``options``: the rendering options, as JSON values;
- ``files``: relative POSIX path -> size in bytes. Every file under ROOT is listed but the manifest
  itself and hidden ones, such as the ``.urdn_cache/`` that evaluation keeps there.

Files added later do not make the data another dataset: the split files say which frames it has.
Listed files missing or resized do.
"""

from __future__ import annotations

import json
from pathlib import Path

from ...fsutil import write_text_atomic
from ...inputs import read_text
from ...strictjson import dumps

NAME = "urdn-synth.json"
FORMAT = 1


def _files(root: Path) -> dict[str, int]:
    out = {}
    for p in sorted(root.rglob("*")):
        rel = p.relative_to(root)
        if p.is_file() and p.name != NAME and not any(part.startswith(".") for part in rel.parts):
            out[rel.as_posix()] = p.stat().st_size
    return out


def write(root: str | Path, options: dict) -> Path:
    """Write ``root/urdn-synth.json`` atomically for the dataset now under ``root``. Returns its path."""
    root = Path(root)
    text = dumps({"format": FORMAT, "options": options, "files": _files(root)}, indent=1, sort_keys=True)
    return write_text_atomic(root / NAME, text + "\n")


def read(root: str | Path) -> dict | None:
    """The manifest under ``root``, or None when there is none or it cannot be read as one."""
    path = Path(root) / NAME
    try:
        m = json.loads(read_text(path, "dataset manifest"))  # a FIFO: one line, never opened
    except (OSError, ValueError):
        return None
    if not isinstance(m, dict) or m.get("format") != FORMAT or not isinstance(m.get("files"), dict) \
            or not isinstance(m.get("options"), dict):
        return None
    return m


def problem(root: str | Path, manifest: dict) -> str | None:
    """Why the data under ``root`` is not the data ``manifest`` lists: a file missing, or of another size.

    None when it is.
    """
    root = Path(root)
    have = _files(root) if root.is_dir() else {}
    want = manifest["files"]
    for name, size in want.items():
        if name not in have:
            return f"{name} is missing"
        if have[name] != size:
            return f"{name} has {have[name]} bytes, the manifest says {size}"
    return None
