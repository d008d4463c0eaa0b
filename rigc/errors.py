"""Errors that rigc reports to users: located, never a traceback.

Every error a user can cause carries a `Mark` (file, 1-based line and
column) so the CLI can print `file:line:col: error: message`.
"""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class Mark:
    """A position in a user's file; line and column are 1-based."""

    file: str
    line: int = 0
    col: int = 0
    # inside an expanded component: the mark of the instantiation (itself possibly
    # inside another instance); printed as notes after the error, never in str()
    via: Mark | None = None

    def __str__(self) -> str:
        if self.line <= 0:
            return self.file
        return f"{self.file}:{self.line}:{self.col}"


class RigcError(Exception):
    """Base of every error rigc raises on purpose. `exit_code` is the CLI's."""

    exit_code = 1

    def __init__(self, message: str, mark: Mark | None = None,
                 more: tuple[tuple[str, Mark | None], ...] = ()):
        super().__init__(message)
        self.message = message
        self.mark = mark
        self.more = tuple(more)  # further (message, mark) pairs found in the same pass

    def format(self) -> str:
        lines = []
        for message, mark in ((self.message, self.mark), *self.more):
            where = f"{mark}: " if mark else ""
            lines.append(f"{where}error: {message}")
            via = mark.via if mark else None
            while via is not None:
                lines.append(f"{via}: note: instantiated here")
                via = via.via
        return "\n".join(lines)

    def __str__(self) -> str:
        return self.format()


class SpecError(RigcError):
    """The spec (or a file it references) is invalid: exit code 2."""

    exit_code = 2


class EvalError(RigcError):
    """Evaluation produced something unusable (e.g. a non-finite value)."""

    exit_code = 1
