"""The training config's keys as text, made from their declarations (``config.key``).

``help_keys()``: the key list of ``urdn train --help``, a line per section with each key's default.
``show(cfg, ws_path)``: the lines of ``urdn train --show-config``: every key, with its help as a comment
line, then ``section.key = value  # SOURCE, default D; UNIT``. The source is the last layer that set
the key (``config.sources``): ``preset NAME``, ``workspace PATH``, ``--config PATH``, ``--set`` or
``command line``; a key no layer set reads ``# default``. The lines are TOML: saved, they load back as ``--config``.
"""

from __future__ import annotations

import json
from typing import Any

from .config import SECTIONS, TrainConfig, key_fields, sources
from .header import _label


def literal(value: Any) -> str:
    """A value as a TOML literal: ``true``, ``20``, ``0.0004``, ``"auto"``."""
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, str):
        return json.dumps(value, ensure_ascii=False)
    return repr(value)


def help_keys() -> list[str]:
    r"""A line per section for ``--help``: ``\[optim] lr=0.0004 batch_size=20 …`` (choices in parentheses).

    The brackets are escaped for rich markup (``\[``)."""
    lines = []
    for section in SECTIONS:
        words = []
        for name, f in key_fields(section).items():
            choices = f.metadata["choices"]
            shown = f" ({' | '.join(map(str, choices))})" if choices else ""
            words.append(f"{name}={literal(f.default)}{shown}")
        lines.append(f"\\[{section}] " + " ".join(words))
    return lines


def show(cfg: TrainConfig, ws_path: str | None = None) -> list[str]:
    """``--show-config``'s lines for a built config (``config.build``); ``ws_path``: the workspace's
    ``urdn.toml``, named as ``workspace PATH`` when it set a key."""
    set_by = sources(cfg)
    lines = []
    for section in SECTIONS:
        for name, f in key_fields(section).items():
            full = f"{section}.{name}"
            hist = set_by.get(full)
            source = _label(hist[-1][0], ws_path) if hist else "default"
            default = f", default {literal(f.default)}" if hist else ""
            unit = f"; {f.metadata['unit']}" if f.metadata["unit"] else ""
            value = getattr(getattr(cfg, section), name)
            lines.append(f"# {f.metadata['help']}")
            lines.append(f"{full} = {literal(value)}  # {source}{default}{unit}")
    return lines
