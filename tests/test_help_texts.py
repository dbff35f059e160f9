"""Every option's help renders literally in ``--help`` (issue 28: rich took ``[onnx]`` in ``pip install
'urdn[onnx]'`` for markup and printed ``pip install 'urdn'``): each bracketed word of a help text, as
the user must read it, is in the rendered help of its command."""

from __future__ import annotations

import re

import typer
from typer.testing import CliRunner

from urdn_cli.cli.main import app


def _commands(group, prefix=()):
    import click

    for name, cmd in group.commands.items():
        if isinstance(cmd, click.Group):
            yield from _commands(cmd, (*prefix, name))
        else:
            yield (*prefix, name), cmd


def test_bracketed_words_of_every_help_render_literally():
    root = typer.main.get_command(app)
    checked = []
    for path, cmd in _commands(root):
        wanted = []
        for p in cmd.params:
            text = getattr(p, "help", None) or ""
            wanted += [w.replace("\\[", "[") for w in re.findall(r"\\?\[[A-Za-z_][\w,.=-]*\]", text)]
        if not wanted:
            continue
        r = CliRunner().invoke(app, [*path, "--help"], env={"COLUMNS": "400", "TERM": "dumb"})
        assert r.exit_code == 0, (path, r.output)
        flat = " ".join(r.output.split())
        for w in wanted:
            assert w in flat, (path, w)
        checked.append((path, wanted))
    assert (("export",), ["[onnx]"]) in checked  # the case that was eaten
