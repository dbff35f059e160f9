"""A lens zoo on disk (``urdn synth OUT --lens-zoo N``): its index ``lenses.json`` and a choice of its lenses.

A folder is a zoo when it holds ``lenses.json`` (``format = "urdn-lens-zoo"``, version 1; written by
``data/synthetic/lens_zoo.py``). Each row names a lens (``lens_NN_<family>``), its camera model
family and its dataset folder (a WoodScape-layout dataset under the zoo). ``read_zoo`` reads and
checks the index; ``select_lenses`` applies ``data.lenses``: a comma list of lens names or family
names, each one with a leading ``-`` excluding what it names. Without a positive entry the choice
starts from every lens; ``""`` keeps them all. Pure: no torch, no image is read.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path

from ..errors import UserError, did_you_mean
from ..inputs import read_text

INDEX = "lenses.json"
FORMAT = "urdn-lens-zoo"


@dataclass(frozen=True)
class ZooLens:
    """One lens of a zoo: its ``name``, camera model ``family`` and dataset folder ``root``."""

    name: str
    family: str
    root: Path


def is_zoo(root: str | Path) -> bool:
    """``root`` is a folder holding a zoo index (``lenses.json``)."""
    return (Path(root) / INDEX).is_file()


def read_zoo(root: str | Path) -> list[ZooLens]:
    """The lenses of the zoo at ``root``, in the index's order (UserError naming ``lenses.json`` when
    it is not a version-1 zoo index, or a lens's dataset folder is missing or outside the zoo)."""
    root = Path(root)
    path = root / INDEX
    try:
        doc = json.loads(read_text(path, "lens zoo index"))  # bounded; a FIFO is one line, never opened
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as e:
        raise UserError(f"cannot read the lens zoo index: {e}", path) from None
    if not isinstance(doc, dict) or doc.get("format") != FORMAT or doc.get("version") != 1:
        raise UserError(f"not a lens zoo index (format {FORMAT!r}, version 1)", path)
    rows = doc.get("lenses")
    if not isinstance(rows, list) or not rows:
        raise UserError("the lens zoo index lists no lenses", path)
    lenses, seen = [], set()
    for i, row in enumerate(rows):
        if not isinstance(row, dict) or not all(isinstance(row.get(k), str) and row.get(k)
                                                for k in ("name", "family", "dataset")):
            raise UserError(f"lens {i} of the index needs string 'name', 'family' and 'dataset'", path)
        if row["name"] in seen:
            raise UserError(f"lens {row['name']!r} is listed twice", path)
        seen.add(row["name"])
        folder = (root / row["dataset"]).resolve()
        if not folder.is_relative_to(root.resolve()):
            raise UserError(f"lens {row['name']!r}: its dataset {row['dataset']!r} is outside the zoo", path)
        if not folder.is_dir():
            raise UserError(f"lens {row['name']!r}: dataset folder not found", root / row["dataset"])
        lenses.append(ZooLens(row["name"], row["family"], root / row["dataset"]))
    return lenses


def select_lenses(lenses: list[ZooLens], spec: str, where: object = "data.lenses") -> list[ZooLens]:
    """The lenses ``spec`` chooses (module docstring), in the zoo's order. UserError for a name that is
    neither a lens nor a family of the zoo (with the closest one), or a choice of no lens."""
    words = [w.strip() for w in str(spec).split(",") if w.strip()]
    known = [x.name for x in lenses] + sorted({x.family for x in lenses})

    def named(word: str) -> set[str]:
        hit = {x.name for x in lenses if word in (x.name, x.family)}
        if not hit:
            raise UserError(f"{spec!r}: {word!r} is neither a lens nor a lens family of the zoo"
                            f"{did_you_mean(word, known)} (lenses.json lists: {', '.join(known)})", where)
        return hit

    keep = {x.name for x in lenses}
    plus = [w for w in words if not w.startswith("-")]
    if plus:
        keep = set().union(*(named(w) for w in plus))
    for w in words:
        if w.startswith("-"):
            keep -= named(w[1:].strip())
    chosen = [x for x in lenses if x.name in keep]
    if not chosen:
        raise UserError(f"{spec!r} selects no lens of the zoo", where)
    return chosen
