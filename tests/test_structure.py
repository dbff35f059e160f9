"""The package's structure: one place for each piece of logic, and layers that do not reach up."""

from __future__ import annotations

import pytest

from urdn_cli.errors import UserError


@pytest.mark.parametrize("text, problem", [
    ("608x224", None), ("608X224", None), ("16384x1", None),
    ("608by224", "must be WxH"), ("608x", "must be WxH"), ("0x10", "must be positive"),
    ("16385x32", "outside the limit of 1..16384"),
])
def test_one_wxh_parser_for_options_config_and_limits(text, problem):
    """``--size`` options (cli.common), ``data.size`` (train.config) and limits share one parser: same
    answers, same problem named; the config adds its multiples-of-32 rule on top."""
    from urdn_cli.cli.common import parse_size as option
    from urdn_cli.limits import parse_size
    from urdn_cli.train.config import ConfigError
    from urdn_cli.train.config import parse_size as config

    if problem is None:
        w, h = (int(v) for v in text.lower().split("x"))
        assert parse_size(text) == option(text) == (w, h)
        return
    for fn, what in ((option, "--size"), (config, "data.size")):
        with pytest.raises(UserError, match=problem) as e:
            fn(text)
        assert str(e.value).startswith(what)
    with pytest.raises(ConfigError, match="or auto"):
        config("608by224")
    with pytest.raises(ConfigError, match="multiples of 32"):
        config("100x64")


def _import_statements(path, package: list[str]):
    """(line, module, names) of every import in a file, function-local ones included: ``import a.b`` is
    (line, "a.b", []), ``from .x import y, z`` is (line, "<package>.x", ["y", "z"]); relative imports
    resolved against ``package`` (the dotted parts of the file's package)."""
    import ast

    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.Import):
            for a in node.names:
                yield node.lineno, a.name, []
        elif isinstance(node, ast.ImportFrom):
            base = package[:len(package) - node.level + 1] if node.level else []
            yield node.lineno, ".".join(base + ([node.module] if node.module else [])), [a.name for a in node.names]


def _imports(path, package: list[str]):
    """(line, dotted name) of every import in a file: the module, and for ``from m import n`` also ``m.n``."""
    for line, mod, names in _import_statements(path, package):
        yield line, mod
        for n in names:
            yield line, f"{mod}.{n}"


def _package_files():
    from pathlib import Path

    import urdn_cli

    root = Path(urdn_cli.__file__).parent
    for f in sorted(root.rglob("*.py")):
        rel = f.relative_to(root)
        yield rel, f, ["urdn_cli", *rel.with_suffix("").parts][:-1]  # the file's package


def test_nothing_below_the_cli_imports_the_cli():
    """The CLI is the top layer: no module of urdn_cli outside ``cli/`` and ``__main__`` imports
    ``urdn_cli.cli`` (at module level or inside a function), so the library never reaches up."""
    found = []
    for rel, f, package in _package_files():
        if rel.parts[0] == "cli" or rel.name == "__main__.py":
            continue
        found += [f"{rel}:{line} imports {m}" for line, m in _imports(f, package)
                  if m == "urdn_cli.cli" or m.startswith("urdn_cli.cli.")]
    assert found == []


def test_the_import_graph_check_sees_relative_and_local_imports(tmp_path):
    """The checker itself: a function-local ``from ..cli.common import console`` two levels down is
    resolved to urdn_cli.cli.common (so the test above cannot pass by not looking)."""
    f = tmp_path / "m.py"
    f.write_text("def show():\n    from ..cli.common import console\n    import urdn_cli.cli.main as m\n")
    got = list(_imports(f, ["urdn_cli", "train"]))
    assert (2, "urdn_cli.cli.common") in got and (2, "urdn_cli.cli.common.console") in got
    assert (3, "urdn_cli.cli.main") in got


def _module_graph() -> dict[str, set[str]]:
    """module -> the modules of urdn_cli it imports (at module level or inside a function). ``from m
    import n`` is an edge to ``m.n`` when that is a module, else to ``m``; a dotted name not a module is
    its longest prefix that is one; a package's ``__init__`` is the package's name; a ``"module:name"``
    string is an edge to the module. The parent packages Python runs on the way are not edges."""
    modules = {".".join(package + ([] if rel.name == "__init__.py" else [rel.stem])): (f, package)
               for rel, f, package in _package_files()}
    graph = {}
    for name, (f, package) in modules.items():
        graph[name] = set()
        for _, mod, names in _import_statements(f, package):
            for target in [f"{mod}.{n}" if f"{mod}.{n}" in modules else mod for n in names] or [mod]:
                while target and target not in modules:
                    target = target.rpartition(".")[0]
                if target and target != name:
                    graph[name].add(target)
        graph[name] |= {m for m in _named_modules(f) if m in modules and m != name}
    return graph


def _named_modules(path):
    """The modules a file names as ``"urdn_cli.<module>:<name>"`` strings (a reference imported later,
    by ``importlib``): a dependency as much as an import is."""
    import ast
    import re

    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.Constant) and isinstance(node.value, str):
            m = re.fullmatch(r"(urdn_cli(?:\.\w+)+):\w+", node.value)
            if m:
                yield m.group(1)


def _circles(graph: dict[str, set[str]]) -> list[frozenset[str]]:
    """The strongly connected components of more than one module (Tarjan): each is one import circle or
    several that share modules."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    found = []

    def visit(v: str) -> None:
        index[v] = low[v] = len(index)
        stack.append(v)
        for w in sorted(graph.get(v, ())):
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in stack:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            component = set()
            while True:
                w = stack.pop()
                component.add(w)
                if w == v:
                    break
            if len(component) > 1:
                found.append(frozenset(component))

    for v in sorted(graph):
        if v not in index:
            visit(v)
    return found


#: Import circles that remain, each with why; a circle not listed here fails, and so does a listed one
#: that is gone (delete its line). Each is a set of packages whose modules the circle stays inside.
KNOWN_CIRCLES: set[frozenset[str]] = set()  # none left (each layout's rendering loop is in its own module)


def _known(circle: frozenset[str]) -> frozenset[str] | None:
    """The KNOWN_CIRCLES entry whose packages hold every module of ``circle``, else None."""
    return next((k for k in KNOWN_CIRCLES if all(m.rpartition(".")[0] in k for m in circle)), None)


def test_no_import_circles_between_modules():
    """No two modules of urdn_cli import each other, directly or round a loop, counting imports inside
    functions (a function-local import is how a circle hides: it runs later, but the modules still lean
    on each other). Listed per module, with the edges that close each circle."""
    graph = _module_graph()
    circles = _circles(graph)
    new = [sorted(f"{a} -> {b}" for a in c for b in graph[a] if b in c) for c in circles if _known(c) is None]
    assert new == []
    stale = KNOWN_CIRCLES - {_known(c) for c in circles}
    assert stale == set(), "these known circles are gone: delete their KNOWN_CIRCLES entries"


def test_the_circle_check_finds_a_circle_through_a_function_local_import(tmp_path):
    """The checker itself: a loop of three modules is found, a chain is not, and a module that only
    reaches the loop stays out of it; an import inside a function and a ``"module:name"`` string are
    both read as edges."""
    assert _circles({"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": {"a"}}) == [frozenset("abc")]
    assert _circles({"a": {"b"}, "b": {"c"}, "c": set()}) == []
    f = tmp_path / "m.py"
    f.write_text("def late():\n    from .store import save\n\nLOOP = 'urdn_cli.data.synthetic.writer:write_kitti'\n")
    assert (2, "urdn_cli.lut.store") in list(_imports(f, ["urdn_cli", "lut"]))
    assert list(_named_modules(f)) == ["urdn_cli.data.synthetic.writer"]


#: The layers, lowest first (docs/design.md, Package layout): a module imports only from its own layer
#: or a lower one. A top-level module or package not named here fails the test until it is placed.
LAYERS = (
    {"errors", "limits", "numeric", "inputs", "fsutil", "strictjson", "locking", "images", "workspace",
     "devices"},
    {"cameras"},
    {"calib", "lut", "nets", "rectify"},
    {"data"},
    {"evaluate"},
    {"train"},
    {"budget", "demo", "cli", "__main__"},
)
#: Imports that still go up a layer, (importer, imported) each with why (none now); one not listed fails,
#: and so does a listed one that is gone (delete its line).
KNOWN_UP: set[tuple[str, str]] = set()


def test_no_import_reaches_up_a_layer():
    """cameras, then calib / lut / nets, then data, evaluate, train, then the demo and the CLI: no import
    (function-local ones included) goes from a lower layer to a higher one, so the trainer's data is
    opened in train/, not in data/ importing the trainer. ``urdn_cli`` itself (the version) is below
    everything."""
    rank = {name: i for i, layer in enumerate(LAYERS) for name in layer}

    def layer(module: str) -> int:
        parts = module.split(".")
        if len(parts) == 1:
            return -1
        assert parts[1] in rank, f"{parts[1]}: place it in LAYERS"
        return rank[parts[1]]

    up = {(a, b) for a, targets in _module_graph().items() for b in targets if layer(a) < layer(b)}
    assert sorted(up - KNOWN_UP) == []
    assert sorted(KNOWN_UP - up) == [], "these imports no longer go up: delete their KNOWN_UP lines"


def test_cli_start_up_loads_no_numpy_torch_or_rich_progress():
    """``urdn --help`` stays light: importing the app and rendering the root help in a fresh interpreter
    loads none of numpy, torch, cv2, scipy, h5py (commands import them when they run); timing against a
    bare typer app is benchmarks/bench_cli_startup.py."""
    import subprocess
    import sys

    code = ("import sys\nsys.argv = ['urdn', '--help']\nfrom urdn_cli.cli.main import app\n"
            "try:\n    app()\nexcept SystemExit:\n    pass\n"
            "print('LOADED:' + ','.join(m for m in ('numpy', 'torch', 'cv2', 'scipy', 'h5py', 'rich.progress') "
            "if m in sys.modules))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stderr
    assert "synth" in out.stdout and "train" in out.stdout  # the help was rendered
    assert out.stdout.rsplit("LOADED:", 1)[1].strip() == ""


def test_train_takes_its_presets_from_the_config_and_its_help_keeps_the_section_names():
    """``urdn train --preset`` accepts exactly ``config.PRESETS`` (defined once), and its help shows
    the config's ``[section]`` names (rich markup would otherwise swallow them)."""
    from typer.testing import CliRunner

    from urdn_cli.cli.main import app
    from urdn_cli.train.config import PRESETS

    r = CliRunner().invoke(app, ["train", "--preset", "huge"])
    assert r.exit_code == 2 and f"--preset must be one of {', '.join(PRESETS)}, got 'huge'" in r.output
    text = " ".join(CliRunner().invoke(app, ["train", "--help"], terminal_width=200).output.split())
    for section in ("[data]", "[model]", "[loss]", "[ablation]", "[optim]", "[run]", "[workspace].data"):
        assert section in text
    assert " | ".join(PRESETS) in text


def test_commands_are_registered_one_way():
    """Every command module adds itself with ``register(app)``, and every leaf command's callback is
    the typer signature wrapped by ``handle_errors`` (bad input is one line and exit 2 everywhere)."""
    import typer

    from urdn_cli.cli import common
    from urdn_cli.cli.main import app

    wrapper_code = common.handle_errors(lambda: None).__code__

    def leaves(t: typer.Typer, prefix: str = ""):
        for c in t.registered_commands:
            yield prefix + (c.name or c.callback.__name__), c.callback
        for g in t.registered_groups:
            yield from leaves(g.typer_instance, prefix + g.name + " ")

    found = dict(leaves(app))
    assert {"calib show", "calib convert", "calib fit", "lut bake", "lut info", "lut check", "init", "synth",
            "train", "eval", "predict", "export", "demo"} <= set(found)
    unwrapped = [n for n, cb in found.items() if cb.__code__ is not wrapper_code]
    assert unwrapped == []


def test_design_map_points_at_files_that_exist():
    """docs/design.md's "Where things live" is one hop to each model, format, loss term, metric and
    schema: every file it names exists, and every lens model and calibration format module is named or
    reachable through a named registry."""
    import re
    from pathlib import Path

    import urdn_cli
    from urdn_cli.cameras import MODELS

    root = Path(urdn_cli.__file__).parent
    text = (root.parent / "docs" / "design.md").read_text()
    table = text.split("### Where things live", 1)[1].split("\n\n", 2)[1]
    named = re.findall(r"`([a-z_/<>.]+\.(?:py|md))`", table)
    assert len(named) > 15
    for name in named:
        if "<" in name:  # a pattern such as cameras/<model>.py: every registered model has its file
            continue
        path = root.parent / name if name.startswith(("docs/", "benchmarks/")) else root / name
        assert path.exists(), name
    assert "cameras/<model>.py" in table and "calib/<format>.py" in table
    for spec in MODELS.values():
        assert (root / "cameras" / f"{spec.__module__.rsplit('.', 1)[1]}.py").exists()
    for f in ("Camera models", "File formats", "Checkpoints", "Dataset layouts", "Conventions"):
        assert f"## {f}" in text
