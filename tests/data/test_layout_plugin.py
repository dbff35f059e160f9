"""A dataset layout is a complete plug-in: its own module and one registry entry, nothing else.

No module outside ``data/layouts/`` compares a layout's name (an AST check), and a toy layout
(``tests/data/toy_layout.py``, registered for one test) is detected, synthesized and evaluated.
"""

from __future__ import annotations

import ast
from pathlib import Path

import numpy as np
import pytest

import urdn_cli
from urdn_cli.data import layouts as L

#: every registered layout name and every ``urdn synth --layout`` name
NAMES = frozenset(L.LAYOUTS) | frozenset(L.synthesizers())


def _names_layout(node: ast.AST) -> bool:
    """``node`` holds a layout's name: a variable or attribute called ``*layout*``, a ``lay.name``, or
    a call of ``detect``/``*layout*``."""
    if isinstance(node, ast.Name):
        return "layout" in node.id.lower()
    if isinstance(node, ast.Attribute):
        if node.attr.lower() == "name":
            base = node.value
            return isinstance(base, (ast.Name, ast.Attribute)) and "lay" in getattr(base, "id", getattr(
                base, "attr", "")).lower()
        return "layout" in node.attr.lower()
    if isinstance(node, ast.Call):
        fn = getattr(node.func, "id", getattr(node.func, "attr", ""))
        return fn == "detect" or "layout" in fn.lower()
    return False


def _name_constants(node: ast.AST) -> set[str]:
    """The layout names a constant, or a tuple/list/set of constants, spells."""
    items = node.elts if isinstance(node, (ast.Tuple, ast.List, ast.Set)) else [node]
    return {n.value for n in items if isinstance(n, ast.Constant) and n.value in NAMES}


def _all_names(items: list) -> bool:
    """Two or more items, each a constant layout name (a report's keys ``frames`` and ``kitti`` beside
    others are not a table of layouts)."""
    return len(items) >= 2 and all(isinstance(n, ast.Constant) and n.value in NAMES for n in items)


def name_decisions(source: str) -> list[tuple[int, str]]:
    """(line, why) of every place in ``source`` that decides by a layout's name: a comparison of a
    layout with a layout name (``layout == "kitti"``, ``lay.name in ("woodscape", ...)``), or a table
    keyed by layout names only (a second list of layouts, ``{"kitti": 10.0, "woodscape": ...}``)."""
    found = []
    for node in ast.walk(ast.parse(source)):
        if isinstance(node, ast.Compare):
            ops = [node.left, *node.comparators]
            if any(_names_layout(o) for o in ops) and any(_name_constants(o) for o in ops):
                found.append((node.lineno, "compares a layout's name"))
        elif isinstance(node, ast.Dict) and _all_names(node.keys):
            found.append((node.lineno, f"a table of layouts {sorted(_name_constants(ast.Tuple(node.keys)))}"))
        elif isinstance(node, (ast.Tuple, ast.List, ast.Set)) and _all_names(node.elts):
            found.append((node.lineno, f"a list of layouts {sorted(_name_constants(node))}"))
    return found


def test_the_check_sees_every_way_of_deciding_by_name():
    """The checker itself: each form the seams used to take is found, and a preset or a format
    compared with the same string is not a layout."""
    bad = ['if layout == "kitti": pass', 'x = layout != "woodscape"', 'if opts.layout not in ("kitti", "frames"): pass',
           'ok = lay.name == "odometry"', 'k = detect(root) == "kitti"', 'FPS = {"kitti": 10.0, "woodscape": 30.0}',
           'KNOWN = ("kitti", "woodscape", "frames")']
    for src in bad:
        assert name_decisions(src), src
    fine = ['if preset == "kitti": pass', 'if spec.name != "kitti": pass', 'if fmt in ("kitti", "both"): pass',
            'layout = "woodscape" if preset == "woodscape_fv" else "kitti"', 'd = {"kitti": 1, "tum": 2}',
            'rep = {"frames": 3, "kitti": {}, "tum": {}}']
    for src in fine:
        assert name_decisions(src) == [], src


def test_no_module_outside_the_layouts_decides_by_a_layout_name():
    """Evaluation, synthesis, training and the CLI ask the ``Layout`` (``data/layouts/__init__.py``)."""
    pkg = Path(urdn_cli.__file__).parent
    found = []
    for path in sorted(pkg.rglob("*.py")):
        rel = path.relative_to(pkg).as_posix()
        if rel.startswith("data/layouts/"):
            continue
        found += [f"{rel}:{line}: {why}" for line, why in name_decisions(path.read_text())]
    assert found == []


@pytest.fixture
def toy(monkeypatch):
    """The toy layout registered for one test: its module and one ``LAYOUTS`` entry."""
    monkeypatch.setitem(L.LAYOUTS, "toy", "tests.data.toy_layout")
    from tests.data import toy_layout

    return toy_layout


def _toy_camera():
    from urdn_cli.cameras import Camera

    return Camera("rectilinear", dict(fx=20.0, fy=20.0, cx=19.5, cy=14.5), 40, 30, name="toy")


def test_a_toy_layout_is_detected_synthesized_and_evaluated(toy, tmp_path):
    """``urdn synth --layout toy`` dispatches to the toy module's writer, the folder is detected as
    ``toy``, and ``evaluate`` scores it with the registry's defaults: LiDAR through the calibration
    file (no extrinsic: the camera frame), distance along the ray, 40 m, the ``range`` mask. Every scan
    point is 10 m away: predictions of 11, 10 and 12 m give abs_rel 0.1, 0 and 0.2, rmse 1, 0 and 2 m."""
    from urdn_cli.calib import write_camera
    from urdn_cli.data import detect_layout, frame_paths
    from urdn_cli.data.synthetic.writer import SynthOptions, synthesize
    from urdn_cli.evaluate import evaluate

    assert L.synthesis("toy").load() is toy.write_synthetic
    calib = write_camera(_toy_camera(), tmp_path / "toy_cam.yaml")
    root = tmp_path / "toy"
    summary = synthesize(SynthOptions(out=root, camera=str(calib), layout="toy", sequences=1, frames=3))
    assert summary["layout"] == "toy" and summary["fps"] == 10.0 and summary["frames"] == 3
    assert detect_layout(root) == "toy"
    assert (root / "splits/toy/test_files.txt").read_text() == "shot 0\nshot 1\nshot 2\n"
    lines = L.split_lines(root, "toy", "test")[1]
    assert [str(ln) for ln in lines] == ["shot 0", "shot 1", "shot 2"]
    fp = frame_paths(root, lines[0])
    assert fp.velodyne == root / "scans/0.bin" and fp.camera_id == "cam"

    preds = tmp_path / "pred.npy"
    np.save(preds, np.stack([np.full((30, 40), v, np.float32) for v in (11.0, 10.0, 12.0)]))
    res = evaluate(root, split="toy", predictions=preds, use_cache=False)
    rep = res.report
    assert rep["layout"] == "toy" and rep["n_images"] == 3 and rep["mask"] == "range"
    assert rep["max_depth"] == 40.0 and rep["crop"] is None
    assert rep["ground_truth"]["value"] == "distance" and rep["ground_truth"]["pixel_rounding"] == "centre"
    assert [r["abs_rel"] for r in res.per_image] == pytest.approx([0.1, 0.0, 0.2], abs=1e-6)
    assert rep["metrics"]["abs_rel"] == pytest.approx(0.1, abs=1e-6)
    assert rep["metrics"]["rmse"] == pytest.approx(1.0, abs=1e-5)
    assert list(rep["by_calibration"]) == ["toy/cam"] and {r["sequence"] for r in res.per_image} == {"toy"}
    assert res.per_image[0]["n_pixels"] == 10 * 14  # every 3rd pixel of 40 x 30
    assert [r["line"] for r in res.per_image] == ["shot 0", "shot 1", "shot 2"]


def test_a_toy_layout_reads_and_writes_its_own_split_lines(toy, tmp_path):
    """The toy's ``shot <n>`` lines go through its ``parse_line`` and ``format_line``. Read without a
    layout, a line goes to the first layout that reads it: KITTI raw complains of ``shot 3`` as of
    Monodepth2's ``image <n>``, and the toy reads it. A KITTI line is still KITTI's."""
    from urdn_cli.data.splits import parse_line, read_split

    line = L.get_layout("toy").parse_line("shot 3")
    assert line == toy.SplitLine("toy", 3, "cam") and str(line) == "shot 3"
    assert parse_line("shot 3") == line and str(parse_line(" shot 3 ", layout="toy")) == "shot 3"
    assert L.get_layout("toy").parse_line("9 0 l") is None
    with pytest.raises(ValueError, match=r"^line 2: expected 'shot <n>' \(a toy split line\), got '9 0 l'$"):
        parse_line("9 0 l", "line 2: ", layout="toy")
    f = tmp_path / "mixed.txt"
    f.write_text("shot 1\n2011_09_26/2011_09_26_drive_0002_sync 69 l\n")
    got = read_split(f)
    assert [str(x) for x in got] == ["shot 1", "2011_09_26/2011_09_26_drive_0002_sync 0000000069 l"]


def test_a_line_no_layout_reads_names_every_syntax_or_the_closest_complaint():
    """Without the toy, ``shot 3`` is KITTI raw's complaint; a line no layout nearly reads lists each
    registered layout's syntax, in ``LAYOUTS`` order."""
    from urdn_cli.data.splits import parse_line

    with pytest.raises(ValueError, match="^line 1: 'shot 3' names an image of KITTI's depth-prediction test set"):
        parse_line("shot 3", "line 1: ")
    with pytest.raises(ValueError) as e:
        parse_line("a/b", "line 4: ")
    assert str(e.value) == ("line 4: expected '<id>_<camera>' (woodscape), '<date>/<drive>_sync <frame> <l|r|2|3>' "
                            "(kitti), '<sequence> <frame> <l|r|2|3>' (odometry) or 'frames <frame> l' (frames), "
                            "got 'a/b'")


def test_a_toy_layout_is_gone_after_its_test():
    """Registered for the test only: the registry holds the four layouts again."""
    assert "toy" not in L.LAYOUTS and "toy" not in L.synthesizers()
