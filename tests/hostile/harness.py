"""Shared checks of the hostile-input suite (issue 25): every case builds its own input, runs the
command as a user would (typer's ``CliRunner``), and asserts exit 2, one stderr line without a
traceback, the inputs unchanged, and nothing new on disk.

Usage::

    with Untouched(tmp_path) as u:           # snapshot every file under tmp_path (bytes and mtime)
        r = invoke("lut", "info", str(table))
    one_error_line(r, "t.h5", "external")    # exit 2, one line naming the file and the cause
    u.assert_unchanged()                     # inputs unchanged, nothing new, nothing removed

Memory probes run under ``address_space_cap`` (``resource.setrlimit(RLIMIT_AS)``) in a child process,
so a regression that allocates gigabytes fails with MemoryError instead of swapping the machine.
"""

from __future__ import annotations

import hashlib
import os
import resource
import subprocess
import sys
from pathlib import Path

from typer.testing import CliRunner

from urdn_cli.cli.main import app

runner = CliRunner()


def invoke(*args: str, input: str | None = None):
    """``urdn ARGS`` in this process; the result has ``exit_code``, ``stdout`` and ``stderr``."""
    return runner.invoke(app, [str(a) for a in args], input=input)


def one_error_line(r, *needles: str) -> str:
    """Assert exit 2 and exactly one ``error: …`` line on stderr containing every needle; return it."""
    assert r.exit_code == 2, (r.exit_code, r.stdout, r.stderr, r.exception)
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("error: "), r.stderr
    assert "Traceback" not in r.stderr and "Traceback" not in r.stdout
    for n in needles:
        assert n in lines[0], (n, lines[0])
    return lines[0]


def _snapshot(root: Path) -> dict[str, tuple[str, int]]:
    out = {}
    for dirpath, dirnames, filenames in os.walk(root, followlinks=False):
        for name in filenames + [d for d in dirnames if os.path.islink(os.path.join(dirpath, d))]:
            p = os.path.join(dirpath, name)
            rel = os.path.relpath(p, root)
            if os.path.islink(p):
                out[rel] = ("link:" + os.readlink(p), 0)
                continue
            try:
                st = os.stat(p)
            except OSError:
                continue
            if not os.path.isfile(p):  # FIFOs, devices: identity only, never read
                out[rel] = (f"special:{st.st_mode:o}", 0)
                continue
            with open(p, "rb") as f:
                out[rel] = (hashlib.sha256(f.read()).hexdigest(), st.st_mtime_ns)
        for d in dirnames:
            rel = os.path.relpath(os.path.join(dirpath, d), root)
            out.setdefault(rel + "/", ("dir", 0))
    return out


class Untouched:
    """Context manager: the files under ``root`` (and any extra ``paths``) before and after.
    ``assert_unchanged()`` fails on a changed, new or removed entry (folders included)."""

    def __init__(self, root: Path, *paths: Path) -> None:
        self.roots = [Path(root), *map(Path, paths)]

    def __enter__(self) -> Untouched:
        self.before = [_snapshot(r) for r in self.roots]
        return self

    def __exit__(self, *exc) -> None:
        return None

    def assert_unchanged(self) -> None:
        for root, before in zip(self.roots, self.before, strict=True):
            after = _snapshot(root)
            new = sorted(set(after) - set(before))
            gone = sorted(set(before) - set(after))
            changed = sorted(k for k in before.keys() & after.keys() if before[k] != after[k])
            assert not (new or gone or changed), f"under {root}: new {new}, removed {gone}, changed {changed}"


def address_space_cap(code: str, gib: float = 3.0, timeout: float = 120.0) -> subprocess.CompletedProcess:
    """Run Python ``code`` in a child whose address space is capped at ``gib`` GiB (RLIMIT_AS): a
    regression that allocates what a hostile file declares fails with MemoryError (non-zero exit, a
    traceback on stderr) instead of swapping. The child gets the ``urdn_cli`` of this checkout."""
    cap = int(gib * 2**30)

    def limit() -> None:
        resource.setrlimit(resource.RLIMIT_AS, (cap, cap))

    env = {**os.environ, "PYTHONPATH": str(Path(__file__).resolve().parents[2]), "OMP_NUM_THREADS": "1"}
    return subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=timeout,
                          preexec_fn=limit, env=env)


def cli_under_cap(args: list[str], gib: float = 3.0, timeout: float = 120.0, cwd: Path | None = None
                  ) -> subprocess.CompletedProcess:
    """``urdn ARGS`` as a child process under ``address_space_cap``."""
    code = ("import sys; from urdn_cli.cli.main import main; sys.argv = ['urdn', *" + repr([str(a) for a in args])
            + "]; main()")
    cap = int(gib * 2**30)

    def limit() -> None:
        resource.setrlimit(resource.RLIMIT_AS, (cap, cap))

    env = {**os.environ, "PYTHONPATH": str(Path(__file__).resolve().parents[2]), "OMP_NUM_THREADS": "1"}
    return subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=timeout,
                          preexec_fn=limit, env=env, cwd=cwd)


def one_error_line_proc(p: subprocess.CompletedProcess, *needles: str) -> str:
    """``one_error_line`` for a child process's result (``cli_under_cap``)."""
    assert p.returncode == 2, (p.returncode, p.stdout[-2000:], p.stderr[-2000:])
    lines = p.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("error: "), p.stderr[-2000:]
    for n in needles:
        assert n in lines[0], (n, lines[0])
    return lines[0]
