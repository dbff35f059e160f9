"""The experiment scripts (``experiments/*.py``, not a package) loaded as modules for their tests."""

from __future__ import annotations

import importlib.util
import sys
from pathlib import Path
from types import ModuleType

ROOT = Path(__file__).resolve().parents[2]


def load(name: str, replace: bool = False) -> ModuleType:
    """``experiments/<name>.py`` as module ``name``, with ``experiments/`` on ``sys.path`` (the scripts import
    each other by bare name). ``replace``: register it under ``name`` even when a module of that name is loaded
    (a process pool finds its jobs by it)."""
    folder = str(ROOT / "experiments")
    if folder not in sys.path:
        sys.path.insert(0, folder)
    spec = importlib.util.spec_from_file_location(name, ROOT / "experiments" / f"{name}.py")
    mod = importlib.util.module_from_spec(spec)
    if replace:
        sys.modules[name] = mod
    else:
        sys.modules.setdefault(name, mod)
    spec.loader.exec_module(mod)
    return mod
