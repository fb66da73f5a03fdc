"""Exceptions raised by casadi_reachgrasp.

Every error derives from :class:`ReachGraspError`, so a caller can catch the
library's errors in one place. Messages say what was wrong and what to do.
"""

from __future__ import annotations

from collections.abc import Iterable


class ReachGraspError(Exception):
    """Base class of every error raised by casadi_reachgrasp."""


class UnknownNameError(ReachGraspError, KeyError):
    """A robot, frame, joint, solver or option name that does not exist."""

    def __init__(self, kind: str, name: str, valid: Iterable[str]) -> None:
        self.kind = kind
        self.name = name
        self.valid = sorted(valid)
        super().__init__(f'{kind} "{name}" not found; valid {kind}s are: {self.valid}')

    def __str__(self) -> str:  # KeyError would otherwise quote the whole message
        return self.args[0]


class ShapeError(ReachGraspError, ValueError):
    """An array argument with the wrong shape."""


class ProblemError(ReachGraspError, ValueError):
    """A problem definition that cannot be built."""


class OutputPathError(ReachGraspError, OSError):
    """An output path that cannot be written."""
