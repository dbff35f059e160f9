"""Errors that the command line reports as one line on stderr with exit code 2."""

from __future__ import annotations


class UserError(Exception):
    """Bad input from the user: a file that cannot be read, a bad value, a missing path.

    The message is one line and names the file (or option) and the problem.
    """

    def __init__(self, message: str, path: object | None = None) -> None:
        self.path = path
        super().__init__(f"{path}: {message}" if path is not None else message)


class CheckFailed(Exception):
    """A command ran, but a check it performs failed (exit code 1)."""
