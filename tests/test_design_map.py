"""docs/design.md's layout map (the tree under "## Package layout") is true for the tree as it is.

Both sides are read when the test runs, so a module moved, added or deleted without its line in the
map fails here. The map's grammar: an entry line starts at an even indent below 12 columns with a
path (``name.py`` or ``name/``) and nests two columns per level; a deeper-indented line continues the
entry above it. Every ``x.py``, ``x/``, ``a/b.py`` in an entry's text is a path inside that entry's
folder (a file entry's: its parent's); ``docs/….md`` is a path from the repository root.
"""

from __future__ import annotations

import re
from pathlib import Path

import urdn_cli

PACKAGE = Path(urdn_cli.__file__).resolve().parent
ROOT = PACKAGE.parent
DESIGN = ROOT / "docs" / "design.md"

PATH_TOKEN = re.compile(r"(?<![\w./<>-])([a-z_][a-z0-9_]*(?:/[a-z_][a-z0-9_]*)*(?:\.py|/))(?![\w/])")
DOC_TOKEN = re.compile(r"(?<![\w./-])(docs/[\w/.-]+\.md)")
ENTRY = re.compile(r"^( *)([A-Za-z_][\w.]*(?:\.py|/))(?:\s{2,}(.*))?$")


def layout_block(text: str) -> list[str]:
    """The lines of the first fenced block after ``## Package layout`` (the map)."""
    section = text.split("\n## Package layout", 1)[1]
    body = section.split("```", 2)[1]
    return body.split("\n")[1:]  # the fence's own line (an info string, if any) is not the map


def named_paths(lines: list[str]) -> tuple[set[Path], list[str]]:
    """Every path the map names, absolute; and the lines that fit neither an entry nor a continuation."""
    named: set[Path] = set()
    odd: list[str] = []
    stack: list[Path] = []  # folder of each open entry level
    here = ROOT  # where the current entry's description tokens resolve
    for line in lines:
        if not line.strip():
            continue
        indent = len(line) - len(line.lstrip(" "))
        match = ENTRY.match(line)
        if match and indent < 12 and indent % 2 == 0 and indent // 2 <= len(stack):
            depth = indent // 2
            del stack[depth:]
            parent = stack[-1] if stack else ROOT
            name = match.group(2)
            path = parent / name.rstrip("/")
            named.add(path)
            if name.endswith("/"):
                stack.append(path)
                here = path
            else:
                here = parent
            description = match.group(3) or ""
        elif indent >= 12 and named:
            description = line
        else:
            odd.append(line)
            continue
        for token in PATH_TOKEN.findall(description):
            named.add(here / token.rstrip("/"))
        for token in DOC_TOKEN.findall(description):
            named.add(ROOT / token)
    return named, odd


def test_map_parses():
    """The map is found, every line of it is an entry or a continuation, and it starts at the package."""
    lines = layout_block(DESIGN.read_text(encoding="utf-8"))
    named, odd = named_paths(lines)
    assert odd == []
    assert lines[0].rstrip() == "urdn_cli/"
    assert PACKAGE in named and len(named) > 100


def test_every_path_in_the_map_exists():
    """A path the map names that the tree lacks (moved, renamed, deleted) is listed by name."""
    named, _ = named_paths(layout_block(DESIGN.read_text(encoding="utf-8")))
    missing = sorted(str(p.relative_to(ROOT)) for p in named if not p.exists())
    assert missing == []


def test_every_module_is_in_the_map():
    """Every module of ``urdn_cli/`` is named by the map (a package's ``__init__.py`` by its folder's
    entry), and so is every subpackage folder."""
    named, _ = named_paths(layout_block(DESIGN.read_text(encoding="utf-8")))
    unnamed = []
    for path in sorted(PACKAGE.rglob("*.py")):
        if "__pycache__" in path.parts:
            continue
        if path.name == "__init__.py" and path.parent != PACKAGE and path.parent in named:
            continue
        if path not in named:
            unnamed.append(str(path.relative_to(ROOT)))
    folders = [p for p in PACKAGE.rglob("*") if p.is_dir() and p.name != "__pycache__" and any(p.glob("*.py"))]
    unnamed += sorted(str(p.relative_to(ROOT)) + "/" for p in folders if p not in named)
    assert unnamed == []


def test_grammar_on_a_toy_map():
    """The parser itself: nesting, continuation lines, a file entry's tokens resolve beside it."""
    lines = [
        "urdn_cli/",
        "  demo.py            see budget.py",
        "  data/              dataset.py,",
        "                     splits.py",
        "    layouts/         __init__.py: frames.py",
        "tests/               conftest.py",
    ]
    named, odd = named_paths(lines)
    assert odd == []
    rel = {str(p.relative_to(ROOT)) for p in named}
    assert rel == {"urdn_cli", "urdn_cli/demo.py", "urdn_cli/budget.py", "urdn_cli/data",
                   "urdn_cli/data/dataset.py", "urdn_cli/data/splits.py", "urdn_cli/data/layouts",
                   "urdn_cli/data/layouts/__init__.py", "urdn_cli/data/layouts/frames.py", "tests",
                   "tests/conftest.py"}
