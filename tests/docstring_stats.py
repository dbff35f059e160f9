"""How docstrings read: mean words per sentence and parentheses per 100 words, per package.

``python -m tests.docstring_stats PATH...`` prints one row per path, a folder or a ``.py`` file. Every
module, class and function docstring counts, read with ``ast``. What is measured is prose:

- a code span (````x````, ```x```, ``:math:`x```) is one word, and its parentheses are not counted;
- a literal block (the indented lines after a ``::``) and doctest lines (``>>>``, ``...``) are dropped;
- a sentence ends at ``.``, ``!`` or ``?`` before a capital, a digit, a quote or a code span, at a
  blank line, and before a list item (``- ``, ``* ``) or a ``Args:``-style section line;
- a word is a token holding a letter or a digit.

The anchors the issue names measure 7–14 words per sentence and 1–4.5 parentheses per 100 words.
"""

from __future__ import annotations

import ast
import re
import sys
from dataclasses import dataclass
from pathlib import Path

CODE = re.compile(r"(?::\w+:)?``.+?``|(?::\w+:)?`[^`]+`")
SENTENCE_END = re.compile(r"(?<=[.!?])\s+(?=[A-Z0-9\"'`(*])")
ITEM = re.compile(r"^\s*(?:[-*] |\d+\. |[A-Z][A-Za-z ]*:$)")
WORD = re.compile(r"\w")


@dataclass(frozen=True)
class Stats:
    """What the prose of some docstrings holds: counts of docstrings, sentences, words and "(" marks."""

    docstrings: int = 0
    sentences: int = 0
    words: int = 0
    parentheses: int = 0

    def __add__(self, other: Stats) -> Stats:
        return Stats(self.docstrings + other.docstrings, self.sentences + other.sentences,
                     self.words + other.words, self.parentheses + other.parentheses)

    @property
    def words_per_sentence(self) -> float:
        """Mean words per sentence; 0 without a sentence."""
        return self.words / self.sentences if self.sentences else 0.0

    @property
    def parentheses_per_100_words(self) -> float:
        """Opening parentheses per 100 words of prose; 0 without a word."""
        return 100.0 * self.parentheses / self.words if self.words else 0.0


def docstrings(source: str) -> list[str]:
    """The module, class and function docstrings of a file's source, cleaned of their indent."""
    return [doc for _, _, doc in located(source)]


def located(source: str) -> list[tuple[int, str, str]]:
    """(line, name, docstring) of every module, class and function docstring of a file's source."""
    found = []
    for node in ast.walk(ast.parse(source)):
        if isinstance(node, (ast.Module, ast.ClassDef, ast.FunctionDef, ast.AsyncFunctionDef)):
            doc = ast.get_docstring(node, clean=True)
            if doc:
                found.append((getattr(node, "lineno", 1), getattr(node, "name", "<module>"), doc))
    return found


def prose_lines(doc: str) -> list[str]:
    """The lines of a docstring without its literal blocks and doctest lines. A line ending in ``::``
    keeps its text; the more-indented lines after it go."""
    out: list[str] = []
    literal_indent = None
    for line in doc.splitlines():
        indent = len(line) - len(line.lstrip())
        if literal_indent is not None:
            if not line.strip() or indent > literal_indent:
                continue
            literal_indent = None
        if line.lstrip().startswith((">>>", "... ")):
            continue
        if line.rstrip().endswith("::"):
            literal_indent = indent
            line = line.rstrip()[:-1]
        out.append(line)
    return out


def sentences(doc: str) -> list[str]:
    """The sentences of a docstring's prose, each with its code spans as one word ``CODE``."""
    paragraphs: list[list[str]] = [[]]
    for line in prose_lines(doc):
        if not line.strip() or ITEM.match(line):
            paragraphs.append([])
        if line.strip():
            paragraphs[-1].append(line.strip())
    out = []
    for p in paragraphs:
        text = CODE.sub("CODE", " ".join(p))
        out += [s for s in SENTENCE_END.split(text) if WORD.search(s)]
    return out


def measure(doc: str) -> Stats:
    """Sentences, words and opening parentheses outside code spans of one docstring."""
    ss = sentences(doc)
    words = sum(sum(1 for t in s.split() if WORD.search(t)) for s in ss)
    return Stats(1, len(ss), words, sum(s.count("(") for s in ss))


def measure_path(path: str | Path) -> Stats:
    """The sum over every ``.py`` file of ``path`` (a folder, recursively, or one file)."""
    path = Path(path)
    files = sorted(path.rglob("*.py")) if path.is_dir() else [path]
    total = Stats()
    for f in files:
        for doc in docstrings(f.read_text(encoding="utf-8")):
            total = total + measure(doc)
    return total


def table(paths: list[str]) -> str:
    """One row per path: docstrings, sentences, words, words per sentence, parentheses per 100 words."""
    rows = [f"{'path':48s} {'docs':>5s} {'sents':>6s} {'words':>6s} {'w/sent':>6s} {'(/100w':>6s}"]
    for p in paths:
        s = measure_path(p)
        rows.append(f"{p:48s} {s.docstrings:5d} {s.sentences:6d} {s.words:6d} "
                    f"{s.words_per_sentence:6.1f} {s.parentheses_per_100_words:6.1f}")
    return "\n".join(rows)


def worst(paths: list[str], words: float = 14.0, parentheses: float = 4.5) -> str:
    """The docstrings of ``paths`` over either bound, most excess words first: where to rewrite."""
    rows = []
    for p in paths:
        p = Path(p)
        for f in sorted(p.rglob("*.py")) if p.is_dir() else [p]:
            for line, name, doc in located(f.read_text(encoding="utf-8")):
                s = measure(doc)
                extra = s.words - words * s.sentences + max(0.0, s.parentheses - parentheses * s.words / 100) * 10
                if extra > 0:
                    rows.append((extra, f"{f}:{line} {name}: {s.words_per_sentence:.1f} w/sent, "
                                        f"{s.parentheses} ( in {s.words} words"))
    return "\n".join(r for _, r in sorted(rows, reverse=True))


if __name__ == "__main__":
    if sys.argv[1:2] == ["--worst"]:
        print(worst(sys.argv[2:]))
    else:
        print(table(sys.argv[1:]))
