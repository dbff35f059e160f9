"""Many hostile cases in one capped child (``harness.address_space_cap``): a child costs seconds of
start-up on a loaded machine, so a module builds its inputs, runs every case in one child and asserts
each case's result in its own test.

A case is ``("cli", [args...])`` (``urdn ARGS`` through typer's CliRunner, in the child) or
``("call", "module:function", [args...])`` (a Python reader; a ``UserError`` becomes exit 2 with the
CLI's ``error: <message>`` line). ``run`` returns, per case id, ``{"exit", "stdout", "stderr",
"exception"}``; a regression that allocates what a file declares dies of MemoryError inside the cap and
shows as a non-2 exit or an exception, one that blocks (a FIFO opened) makes the child time out.
"""

from __future__ import annotations

import json
from types import SimpleNamespace

from .harness import address_space_cap

_CHILD = r'''
import importlib, json, sys, traceback
from typer.testing import CliRunner
from urdn_cli.cli.main import app
from urdn_cli.errors import UserError

cases = json.loads(sys.argv[1] if len(sys.argv) > 1 else CASES)
out = {}
runner = CliRunner()
for cid, case in cases.items():
    try:
        if case[0] == "cli":
            r = runner.invoke(app, case[1])
            out[cid] = {"exit": r.exit_code, "stdout": r.stdout, "stderr": r.stderr,
                        "exception": None if r.exception is None or isinstance(r.exception, SystemExit)
                        else repr(r.exception)[:500]}
        else:
            mod, fn = case[1].split(":")
            try:
                got = getattr(importlib.import_module(mod), fn)(*case[2])
                out[cid] = {"exit": 0, "stdout": repr(got)[:200], "stderr": "", "exception": None}
            except UserError as e:
                out[cid] = {"exit": 2, "stdout": "", "stderr": f"error: {e}\n", "exception": None}
    except BaseException as e:  # MemoryError under the cap, anything else: the case fails, the rest run
        out[cid] = {"exit": -1, "stdout": "", "stderr": traceback.format_exc()[-1500:], "exception": repr(e)[:500]}
print("RESULTS " + json.dumps(out))
'''


def run(cases: dict[str, tuple], cwd: str, gib: float = 2.5, timeout: float = 300.0) -> dict[str, SimpleNamespace]:
    """Run ``cases`` (id -> case, see the module docstring) in one child capped at ``gib`` GiB, in the
    folder ``cwd`` (so that no ``urdn.toml`` of the checkout is read); the results as objects
    ``harness.one_error_line`` takes (``exit_code``, ``stdout``, ``stderr``)."""
    listed = json.dumps({k: list(v) for k, v in cases.items()})
    code = f"import os; os.chdir({str(cwd)!r})\nCASES = {listed!r}\n" + _CHILD
    p = address_space_cap(code, gib=gib, timeout=timeout)
    line = next((ln for ln in p.stdout.splitlines() if ln.startswith("RESULTS ")), None)
    assert line is not None, (p.returncode, p.stdout[-2000:], p.stderr[-3000:])
    got = json.loads(line[len("RESULTS "):])
    return {k: SimpleNamespace(exit_code=v["exit"], stdout=v["stdout"], stderr=v["stderr"],
                               exception=v["exception"]) for k, v in got.items()}
