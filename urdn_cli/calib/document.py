"""A calibration file as read: its text, checked once by ``read_text``, and ``Doc``, its JSON or YAML parse.

The registry, ``formats.py``, detects a format from a ``Doc``. The format modules parse the same
``Doc``. Both import this module, so neither imports the other for it.
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from ..errors import UserError


@dataclass
class Doc:
    """A calibration file's text with its JSON or YAML parse, each done at most once."""

    text: str
    path: Path
    _parsed: dict = field(default_factory=dict, repr=False)

    @property
    def head(self) -> str:
        return self.text.lstrip("\ufeff \t\r\n")

    @property
    def kind(self) -> str:
        """``xml``, ``json`` or ``other``, from the first character. ``other`` is YAML or a text format."""
        h = self.head
        return "xml" if h.startswith("<") else "json" if h[:1] in ("{", "[") else "other"

    def json(self) -> Any:
        """The JSON value; UserError for invalid JSON."""
        if "json" not in self._parsed:
            try:
                self._parsed["json"] = json.loads(self.text)
            except json.JSONDecodeError as e:
                raise UserError(f"not valid JSON: {e.msg} at line {e.lineno}", self.path) from None
            except ValueError as e:  # an integer of more than 4300 digits (Python's int-string limit)
                from ..numeric import int_limit

                if int_limit(e) is None:
                    raise
                raise UserError(int_limit(e), self.path) from None
            except RecursionError:
                raise UserError("JSON nested too deeply: not a calibration file", self.path) from None
        return self._parsed["json"]

    def yaml(self) -> Any:
        """The YAML value, by ``_yaml.safe_load``: OpenCV headers and tags, expansion budget. UserError if invalid."""
        if "yaml" not in self._parsed:
            from . import _yaml

            self._parsed["yaml"] = _yaml.safe_load(self.text, self.path)
        return self._parsed["yaml"]

    def mapping(self) -> dict | None:
        """The YAML or JSON value when it is a mapping with string keys, else None."""
        data = self.json() if self.kind == "json" else self.yaml()
        return data if isinstance(data, dict) else None


def read_text(path: Path) -> str:
    """The file's text.

    UserError for a missing, empty, binary or non-UTF-8 file, and for one over ``inputs.MAX_TEXT_BYTES``.
    UserError too for a folder, a FIFO or a device. Those are never opened for reading, so nothing blocks.
    """
    from ..inputs import MAX_TEXT_BYTES, read_bytes

    data = read_bytes(path, "calibration file", MAX_TEXT_BYTES)
    if not data.strip():
        raise UserError("empty file, not a calibration", path)
    if b"\0" in data:
        raise UserError("binary data, not a calibration file", path)
    try:
        return data.decode("utf-8-sig")
    except UnicodeDecodeError:
        raise UserError("binary data (not UTF-8 text), not a calibration file", path) from None
