"""Errors that reach users as one line: what is wrong, where (file, field, value), and what to do.

The CLI maps every :class:`BroadbenchError` to ``error: <message>`` and exit code 2; anything else
is a bug and keeps its traceback.
"""

from __future__ import annotations


class BroadbenchError(Exception):
    """Base class of all expected, user-facing errors."""

    def __init__(self, problem: str, *, where: str | None = None, hint: str | None = None, argument: str | None = None):
        # ``argument`` names the library argument at fault (e.g. "jobs") in the library's own terms, so
        # that a front end can point at its spelling of it (the CLI adds "--jobs").
        self.problem, self.where, self.hint, self.argument = problem, where, hint, argument
        super().__init__(self.one_line())

    def one_line(self) -> str:
        text = f"{self.where}: {self.problem}" if self.where else self.problem
        return f"{text} — {self.hint}" if self.hint else text


class DataError(BroadbenchError):
    """A data file is missing, unreadable, or has a field of the wrong shape, dtype or content."""


class SelectionError(BroadbenchError):
    """A trial, group, algorithm or parameter named by the user does not exist."""


class IntegrityError(DataError):
    """A downloaded file does not match its published checksum or size."""


class FetchError(BroadbenchError):
    """The dataset could not be downloaded (offline, server error)."""
