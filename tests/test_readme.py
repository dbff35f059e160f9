"""The README is the front door: its first code block is the two commands (`.ci/run` runs the second),
and every relative link in it, and in the docs it sends readers to first, resolves to a file."""

from __future__ import annotations

import re
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
DEMO = "pip install torch==2.13.0 && pip install -e . && urdn demo urdn-demo"
TESTS = 'pip install torch==2.13.0 && pip install -e ".[test]" && python -m pytest -n 2'
LINK = re.compile(r"\[[^\]]*\]\(([^)\s]+)\)")
FRONT_DOCS = ("README.md", "docs/usage.md", "docs/datasets.md", "docs/performance.md")


def first_code_block(text: str) -> list[str]:
    """The lines inside the first fenced code block of a Markdown text."""
    body = text.split("```", 2)[1]
    return body.split("\n")[1:]


def test_first_code_block_is_the_two_commands():
    """The demo command comes first, the test command second, each byte for byte on its own line."""
    lines = [ln for ln in first_code_block((ROOT / "README.md").read_text(encoding="utf-8"))
             if ln.strip() and not ln.lstrip().startswith("#")]
    assert lines == [DEMO, TESTS]


def test_ci_runs_the_readmes_test_command():
    """`.ci/run` is the test command split into its steps: the same torch pin, extras and pytest call."""
    ci = (ROOT / ".ci" / "run").read_text(encoding="utf-8")
    assert '"torch==2.13.0"' in ci and '-e ".[test]"' in ci and "python -m pytest -n 2" in ci


def relative_links(text: str) -> list[str]:
    """Every link target that is neither a URL nor an anchor in the same page, without its anchor."""
    targets = []
    for target in LINK.findall(text):
        if re.match(r"^[a-z][a-z0-9+.-]*:", target) or target.startswith("#"):
            continue
        targets.append(target.split("#", 1)[0])
    return targets


@pytest.mark.parametrize("page", FRONT_DOCS)
def test_every_relative_link_resolves(page):
    """A link to a moved or renamed file fails here, naming it."""
    path = ROOT / page
    targets = relative_links(path.read_text(encoding="utf-8"))
    assert page != "README.md" or len(targets) >= 5
    missing = [t for t in targets if not (path.parent / t).is_file()]
    assert missing == []


def slug(heading: str) -> str:
    """GitHub's anchor for a Markdown heading: lower case, punctuation dropped, spaces to hyphens."""
    return re.sub(r"[^\w\- ]", "", heading.strip().lower()).replace(" ", "-")


@pytest.mark.parametrize("page", FRONT_DOCS)
def test_every_anchor_is_a_heading(page):
    """A link ``file.md#anchor`` (or ``#anchor``) names a heading of that file."""
    path = ROOT / page
    for target in LINK.findall(path.read_text(encoding="utf-8")):
        if re.match(r"^[a-z][a-z0-9+.-]*:", target) or "#" not in target:
            continue
        name, anchor = target.split("#", 1)
        linked = (path.parent / name) if name else path
        if linked.suffix != ".md" or not linked.is_file():
            continue
        headings = re.findall(r"^#+ (.+)$", linked.read_text(encoding="utf-8"), flags=re.M)
        assert anchor in {slug(h) for h in headings}, target


def test_relative_links_parser():
    """URLs and same-page anchors are skipped; a file's anchor is cut off."""
    text = "[a](docs/a.md#x) [b](https://x.org/y.md) [c](#here) [d](CHANGELOG.md)"
    assert relative_links(text) == ["docs/a.md", "CHANGELOG.md"]
    assert slug("Comparing raw (`evaluate/compare.py`)") == "comparing-raw-evaluatecomparepy"
    assert slug("KITTI odometry (visual odometry)") == "kitti-odometry-visual-odometry"
