"""Each layout reads and writes its own split lines (``parse_line``, ``format_line``, ``LINE_SYNTAX``).

The text a built-in layout gives a line is the text urdn gave it before the syntaxes moved into the
layouts, so reports, caches and prediction files name the same frames.
"""

from __future__ import annotations

import pytest

from urdn_cli.data import layouts as L
from urdn_cli.data.split_files import SplitLine
from urdn_cli.errors import UserError

#: layout -> (a line as written, the SplitLine it reads to, the line as urdn names it)
LINES = {
    "kitti": ("2011_09_26/2011_09_26_drive_0002_sync/ 69 2",
              SplitLine("2011_09_26/2011_09_26_drive_0002_sync", 69, "2"),
              "2011_09_26/2011_09_26_drive_0002_sync 0000000069 2"),
    "odometry": ("9 0 l", SplitLine("9", 0, "l"), "9 0000000000 l"),
    "woodscape": ("00012_FV.png", SplitLine("", 12, "FV"), "00012_FV"),
    "frames": ("frames 7 l", SplitLine("frames", 7, "l"), "frames 0000000007 l"),
}


@pytest.mark.parametrize("name", sorted(LINES))
def test_a_layout_reads_its_line_and_writes_it_back(name):
    """The layout's line reads to the SplitLine, its text is the layout's ``format_line``. That text is
    what a line made without a layout prints, and it reads back to the same line."""
    text, line, named = LINES[name]
    lay = L.get_layout(name)
    got = lay.parse_line(text)
    assert got == line and str(got) == lay.format_line(line) == named
    assert str(line) == named  # made without a layout: the same text
    assert lay.parse_line(named) == line
    assert L.parse_line(text) == line  # without a layout: the first that reads it


def test_a_known_layout_reads_only_its_syntax(tmp_path):
    """Read by the WoodScape layout, a KITTI line is refused with WoodScape's syntax; read by KITTI, an
    id is. Without a layout, one file may hold both."""
    f = tmp_path / "s.txt"
    f.write_text("\ufeff00012_FV\n\n2011_09_26/2011_09_26_drive_0002_sync 69 l\n")
    assert L.read_split(f) == [LINES["woodscape"][1], SplitLine("2011_09_26/2011_09_26_drive_0002_sync", 69, "l")]
    with pytest.raises(UserError, match=r"s\.txt: line 3: expected '<id>_<camera>' \(a woodscape split line\)"):
        L.read_split(f, "woodscape")
    with pytest.raises(UserError, match=r"line 1: expected '<date>/<drive>_sync <frame> <l\|r\|2\|3>' \(a kitti"):
        L.read_split(f, "kitti")


def test_split_lines_read_through_the_datasets_layout(tmp_path):
    """``split_lines`` reads a dataset's split with the layout it detects: a WoodScape folder's split
    holding a KITTI line names the WoodScape syntax."""
    (tmp_path / "rgb_images").mkdir()
    split = tmp_path / "splits" / "s"
    split.mkdir(parents=True)
    (split / "test_files.txt").write_text("00012_FV\n00013_RV\n")
    path, lines = L.split_lines(tmp_path, "s", "test")
    assert path == split / "test_files.txt" and [str(x) for x in lines] == ["00012_FV", "00013_RV"]
    (split / "test_files.txt").write_text("00012_FV\n9 0 l\n")
    with pytest.raises(UserError, match="line 2: expected '<id>_<camera>' \\(a woodscape split line\\), got '9 0 l'"):
        L.split_lines(tmp_path, "s", "test")


def test_eval_reads_a_named_split_file_through_the_datasets_layout(tmp_path):
    """``urdn eval --split-file`` on a WoodScape folder: a KITTI line in the file is refused with the
    WoodScape syntax, naming the file (before, any layout's line was accepted there)."""
    from urdn_cli.evaluate.sources import resolve_split

    (tmp_path / "rgb_images").mkdir()
    f = tmp_path / "mine.txt"
    f.write_text("00012_FV\n2011_09_26/2011_09_26_drive_0002_sync 69 l\n")
    with pytest.raises(UserError, match=r"mine\.txt: line 2: expected '<id>_<camera>' \(a woodscape split line\)"):
        resolve_split(tmp_path, "test", f)
    f.write_text("00012_FV\n00013_RV\n")
    assert [str(x) for x in resolve_split(tmp_path, "test", f)[1]] == ["00012_FV", "00013_RV"]
