"""The workspace file ``urdn.toml``: defaults for every command, found in the working folder or a parent.

Precedence: command-line flags, then ``urdn.toml``, then built-in defaults. Relative paths in the
file are resolved against the folder that holds it.

Layout::

    [workspace]          # written by `urdn init`
    data = "data/"       # dataset root
    calib = "calib.yaml" # calibration file
    camera = "02"        # camera id inside the calibration file
    size = "608x224"     # training size
    luts = "luts/"       # folder of ray lookup tables (default: luts/ beside urdn.toml)
    [lut]                # `urdn lut bake` defaults
    scales = 4
    crop = "0,0,1392,512"
    [train]              # any train config key (see `urdn train --help`)

``write`` (used by ``urdn init``) merges keys into the file, storing paths relative to its folder
so that a workspace can be moved; other tables and keys are kept (comments are not).
"""

from __future__ import annotations

import os
import sys
from pathlib import Path
from typing import Any

from .errors import UserError
from .inputs import read_text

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
    data = _parse(f)
    ws = data.get("workspace", {})
    if not isinstance(ws, dict):
        raise UserError("[workspace] must be a table", f)
    for k in PATH_KEYS:
        if isinstance(ws.get(k), str):
            ws[k] = str((f.parent / ws[k]).resolve())
    data["workspace"] = ws
    data["_path"] = str(f)
    return data


def _parse(f: Path) -> dict[str, Any]:
    """The TOML of ``f``; UserError naming it when it does not parse (an integer of more than 4300 digits
    included: Python's int-string limit is one line, not a traceback)."""
    try:
        return tomllib.loads(read_text(f, "workspace file"))
    except (OSError, UnicodeDecodeError, tomllib.TOMLDecodeError) as e:
        raise UserError(f"cannot parse workspace file: {e}".replace("\n", " "), f) from None
    except ValueError as e:
        from .numeric import int_limit

        if int_limit(e) is None:
            raise
        raise UserError(f"cannot parse workspace file: {int_limit(e)}", f) from None


def default(key: str, given: Any = None, start: str | Path | None = None) -> Any:
    """``given`` if not None, else ``[workspace].key`` from the nearest urdn.toml, else None."""
    if given is not None:
        return given
    return load(start).get("workspace", {}).get(key)


def resolve(given: dict[str, Any], table: str | None = None, builtin: dict[str, Any] | None = None,
            shared: tuple[str, ...] = (), paired: dict[str, str] | None = None,
            start: str | Path | None = None) -> dict[str, Any]:
    """The one place the precedence flag > urdn.toml > built-in is decided (lut, eval, predict, synth;
    training layers its config the same way in ``train/config.py``).

    For each key of ``given`` (the flags, None when not passed): the flag; else ``[table].key``; else,
    for keys in ``shared``, ``[workspace].key``; else ``builtin[key]`` (None when absent). A key of
    ``paired`` (e.g. ``{"camera": "calib"}``) is taken from urdn.toml only when its partner came from
    there too: a camera id in urdn.toml belongs to urdn.toml's calibration, not to a ``--calib`` file.
    The result also says where each value came from: ``out["_from"][key]`` is ``flag``, ``urdn.toml``
    or ``default``."""
    builtin = builtin or {}
    paired = paired or {}
    data = load(start) if any(v is None for v in given.values()) else {}
    sec = data.get(table, {}) if table else {}
    if not isinstance(sec, dict):
        raise UserError(f"[{table}] must be a table", data.get("_path"))
    ws = data.get("workspace", {})
    out: dict[str, Any] = {}
    source: dict[str, str] = {}
    for key in sorted(given, key=lambda k: k in paired):  # partners first
        if given[key] is not None:
            out[key], source[key] = given[key], "flag"
        elif key in paired and source.get(paired[key]) == "flag":
            out[key], source[key] = builtin.get(key), "default"
        elif sec.get(key) is not None:
            out[key], source[key] = sec[key], "urdn.toml"
        elif key in shared and ws.get(key) is not None:
            out[key], source[key] = ws[key], "urdn.toml"
        else:
            out[key], source[key] = builtin.get(key), "default"
    out["_from"] = source
    return out


def section(name: str, start: str | Path | None = None) -> dict[str, Any]:
    """The ``[name]`` table of the nearest urdn.toml (``{}`` when absent). UserError if not a table."""
    data = load(start)
    sec = data.get(name, {})
    if not isinstance(sec, dict):
        raise UserError(f"[{name}] must be a table", data.get("_path"))
    return sec


def folder(start: str | Path | None = None) -> Path | None:
    """The folder holding the nearest urdn.toml, or None outside a workspace."""
    f = find(start)
    return None if f is None else f.parent


def luts_folder(start: str | Path | None = None) -> Path:
    """``[workspace].luts``, else ``luts/`` beside the nearest urdn.toml, else ``luts`` (relative)."""
    given = default("luts", None, start)
    if given:
        return Path(given)
    ws = folder(start)
    return ws / "luts" if ws is not None else Path("luts")


def write(directory: str | Path, values: dict[str, Any], table: str = "workspace",
          remove: tuple[str, ...] = ()) -> Path:
    """Merge ``values`` into ``[table]`` of ``<directory>/urdn.toml`` (created when missing); None
    values are skipped, keys in ``remove`` deleted. Path keys are stored relative to ``directory``.
    Atomic; returns the file. UserError when an existing file does not parse."""
    import tomli_w

    from .fsutil import write_text_atomic

    d = Path(directory).resolve()
    f = d / FILENAME
    data: dict[str, Any] = {}
    if f.is_file():
        data = _parse(f)
    sec = data.setdefault(table, {})
    if not isinstance(sec, dict):
        raise UserError(f"[{table}] must be a table", f)
    for k in remove:
        sec.pop(k, None)
    for k, v in values.items():
        if v is None:
            continue
        if k in PATH_KEYS and table == "workspace":
            v = _relative(Path(v), d)
        sec[k] = v
    d.mkdir(parents=True, exist_ok=True)
    return write_text_atomic(f, tomli_w.dumps(data))


def _relative(p: Path, base: Path) -> str:
    """``p`` relative to ``base`` when it is on the same drive, else absolute; POSIX separators."""
    p = p.resolve()
    try:
        return Path(os.path.relpath(p, base)).as_posix()
    except ValueError:  # pragma: no cover - another drive on Windows
        return p.as_posix()
