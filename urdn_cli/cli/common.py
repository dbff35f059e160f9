"""Shared CLI plumbing: error handling (exit codes), size parsing, output helpers.

Exit codes: 0 done; 1 ran but a check failed (``CheckFailed``); 2 bad input (``UserError``): one
line on stderr naming the file and the problem, no traceback.
"""

from __future__ import annotations

import functools
import sys
from collections.abc import Callable
from typing import Any, TypeVar

import typer

from ..errors import CheckFailed, UserError

F = TypeVar("F", bound=Callable[..., Any])


def fail(message: str, code: int = 2) -> typer.Exit:
    """Print ``error: message`` on one line of stderr and return the Exit to raise."""
    line = " ".join(str(message).split())
    typer.echo(f"error: {line}", err=True)
    return typer.Exit(code)


def handle_errors(fn: F) -> F:
    """Decorator for command bodies: UserError and OSError -> exit 2, CheckFailed -> exit 1, one line each."""

    @functools.wraps(fn)
    def wrapper(*args: Any, **kwargs: Any) -> Any:
        try:
            return fn(*args, **kwargs)
        except UserError as e:
            raise fail(str(e), 2) from None
        except CheckFailed as e:
            raise fail(str(e), 1) from None
        except OSError as e:  # a folder that cannot be created, a disk that is full: name the path
            where = f"{e.filename}: " if e.filename else ""
            raise fail(f"{where}{e.strerror or e}", 2) from None
        except ValueError as e:  # the last net for Python's int-string limit (the readers name their file)
            from ..numeric import int_limit

            if int_limit(e) is None:
                raise
            raise fail(f"the input {int_limit(e)}", 2) from None

    return wrapper  # type: ignore[return-value]


def parse_size(text: str, what: str = "--size") -> tuple[int, int]:
    """``"608x224"`` -> (608, 224); UserError naming the option otherwise (``limits.parse_size``)."""
    from ..limits import parse_size as parse

    return parse(text, what)


def finite_option(value: float | None, what: str) -> float | None:
    """``value`` unless it is NaN or infinite (UserError naming the option); None passes."""
    if value is None:
        return None
    from ..limits import finite

    return finite(value, what)


def print_json(data: Any) -> None:
    """Machine output on stdout: strict JSON (``strictjson.dumps``: a figure that does not exist or is
    not finite is ``null``, never ``NaN``)."""
    from ..strictjson import dumps

    sys.stdout.write(dumps(data, indent=2) + "\n")


def progress_bar(*columns: Any, console: Any, transient: bool = False, disable: bool = False, **kw: Any):
    """A rich ``Progress`` (``columns``, on ``console``) that prints only the bars: rich's ``stop`` adds a
    blank line on a console that is not a terminal (a pipe, a log, a test), which then stands before the
    ``error:`` line of a command that fails inside the bar; and a ``transient`` bar, cleared on a
    terminal, is not drawn at all elsewhere. A bar never started, or without a task, stops silently; one
    with tasks ends its last line there."""
    from rich.progress import Progress

    class _Bars(Progress):
        def stop(self) -> None:
            if self.disable or not self.live.is_started:
                return
            self.live.stop()
            if not self.console.is_interactive and any(t.visible for t in self.tasks):
                self.console.print()  # off a terminal the last render has no line end of its own

    off = disable or (transient and not console.is_terminal)
    return _Bars(*columns, console=console, transient=transient, disable=off, **kw)


def console(stderr: bool = False):
    """A rich console (progress goes to stderr so that ``--json`` stdout stays clean)."""
    from rich.console import Console

    return Console(stderr=stderr)
