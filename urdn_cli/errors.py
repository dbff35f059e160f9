"""Errors that the command line reports as one line on stderr with exit code 2."""

from __future__ import annotations


class UserError(Exception):
    """Bad input from the user: a file that cannot be read, a bad value, a missing path.

    The message is one line and names the file (or option) and the problem.
    """

    def __init__(self, message: str, path: object | None = None) -> None:
        self.path = path
        super().__init__(f"{path}: {message}" if path is not None else message)


def did_you_mean(word: object, choices) -> str:
    """`` (did you mean 'x'?)`` naming the closest of ``choices`` to ``word`` (``difflib``, ratio ≥ 0.6),
    or ``""`` when none is close: for a message about an unknown name."""
    import difflib

    close = difflib.get_close_matches(str(word), [str(c) for c in choices], n=1, cutoff=0.6)
    return f" (did you mean {close[0]!r}?)" if close else ""


class CheckFailed(Exception):
    """A command ran, but a check it performs failed (exit code 1)."""
