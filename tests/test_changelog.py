"""CHANGELOG.md keeps the Keep a Changelog form, and the newest release is the package's version."""

from __future__ import annotations

import re
import sys
from pathlib import Path

import urdn_cli

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover
    import tomli as tomllib

ROOT = Path(__file__).resolve().parent.parent
KINDS = {"Added", "Changed", "Deprecated", "Removed", "Fixed", "Security"}
RELEASE = re.compile(r"^## \[(\d+\.\d+\.\d+)\] - (\d{4}-\d{2}-\d{2})$")


def sections(text: str) -> list[tuple[str, list[str]]]:
    """The ``## `` sections of a changelog, in order: (heading, its lines)."""
    out: list[tuple[str, list[str]]] = []
    for line in text.splitlines():
        if line.startswith("## "):
            out.append((line, []))
        elif out:
            out[-1][1].append(line)
    return out


def test_version_is_one_number():
    """pyproject.toml's version is ``urdn_cli.__version__`` (what ``urdn --version`` prints)."""
    project = tomllib.loads((ROOT / "pyproject.toml").read_text(encoding="utf-8"))["project"]
    assert project["version"] == urdn_cli.__version__


def test_changelog_form():
    """``[Unreleased]`` first, then released versions, newest first, each dated; the newest is the
    package's version; every change is a bullet under Added, Changed, Fixed (or the other kinds)."""
    parts = sections((ROOT / "CHANGELOG.md").read_text(encoding="utf-8"))
    assert parts[0][0] == "## [Unreleased]"
    releases = [RELEASE.match(heading) for heading, _ in parts[1:]]
    assert releases and all(releases), [h for h, _ in parts[1:]]
    versions = [tuple(int(x) for x in m.group(1).split(".")) for m in releases]
    assert versions == sorted(versions, reverse=True) and len(set(versions)) == len(versions)
    assert releases[0].group(1) == urdn_cli.__version__
    dates = [m.group(2) for m in releases]
    assert dates == sorted(dates, reverse=True)
    for heading, lines in parts:
        kind = None
        for line in lines:
            if line.startswith("### "):
                kind = line[4:].strip()
                assert kind in KINDS, (heading, line)
            elif line.startswith("- "):
                assert kind is not None, (heading, "a change outside Added/Changed/Fixed", line)


def test_released_changes_are_one_line_each():
    """In a released version every change is one line (the detail is in the commits)."""
    for heading, lines in sections((ROOT / "CHANGELOG.md").read_text(encoding="utf-8"))[1:]:
        body = [ln for ln in lines if ln.strip()]
        for before, line in zip(body, body[1:], strict=False):
            assert not (line.startswith("  ") and before.startswith(("- ", "  "))), (heading, line)
