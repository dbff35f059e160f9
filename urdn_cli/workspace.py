"""The workspace file ``urdn.toml``: defaults for every command, found in the working folder or a parent.

Precedence: command-line flags, then ``urdn.toml``, then built-in defaults. Relative paths in the
file are resolved against the folder that holds it.

Layout::

    [workspace]          # written by `urdn init`
    data = "data/"       # dataset root
    calib = "calib.yaml" # calibration file
    camera = "02"        # camera id inside the calibration file
    size = "608x224"     # training size
    [train]              # any train config key (see `urdn train --help`)
"""

from __future__ import annotations

import sys
from pathlib import Path
from typing import Any

from .errors import UserError

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover
    import tomli as tomllib

FILENAME = "urdn.toml"
PATH_KEYS = ("data", "calib", "luts", "run_dir")


def find(start: str | Path | None = None) -> Path | None:
    """The nearest ``urdn.toml`` in ``start`` (default: the working folder) or a parent."""
    here = Path(start or Path.cwd()).resolve()
    for d in (here, *here.parents):
        f = d / FILENAME
        if f.is_file():
            return f
    return None


def load(start: str | Path | None = None) -> dict[str, Any]:
    """The parsed workspace file (``{}`` when there is none), paths resolved against its folder.

    Adds ``_path`` (the file) when one was found. Raises UserError for a file that does not parse.
    """
    f = find(start)
    if f is None:
        return {}
    try:
        data = tomllib.loads(f.read_text())
    except (OSError, UnicodeDecodeError, tomllib.TOMLDecodeError) as e:
        raise UserError(f"cannot parse workspace file: {e}".replace("\n", " "), f) from None
    ws = data.get("workspace", {})
    if not isinstance(ws, dict):
        raise UserError("[workspace] must be a table", f)
    for k in PATH_KEYS:
        if isinstance(ws.get(k), str):
            ws[k] = str((f.parent / ws[k]).resolve())
    data["workspace"] = ws
    data["_path"] = str(f)
    return data


def default(key: str, given: Any = None, start: str | Path | None = None) -> Any:
    """``given`` if not None, else ``[workspace].key`` from the nearest urdn.toml, else None."""
    if given is not None:
        return given
    return load(start).get("workspace", {}).get(key)
