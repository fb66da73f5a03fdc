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
    """An output path that cannot be written, or that another output would overwrite."""


class TrajectoryFileError(ReachGraspError, ValueError):
    """An exported trajectory (CSV) or its JSON sidecar that is missing or malformed."""


def require(condition: bool, message: str) -> None:
    """Raise ProblemError(message) unless ``condition``: argument checks at build time."""
    if not condition:
        raise ProblemError(message)


def is_integer(value) -> bool:
    """True for an int that is not a bool (``steps=2.5`` or ``steps=True`` is not a count)."""
    return isinstance(value, int) and not isinstance(value, bool)


def is_number(value) -> bool:
    """True for a finite int or float that is not a bool."""
    return (isinstance(value, (int, float)) and not isinstance(value, bool)
            and bool(abs(value) < float("inf")))
