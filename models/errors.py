"""Typed errors shared by every layer.

Every error a user can cause names the field, the value, the valid range and a fix, so the CLI can
print one line and exit with status 2. Solver failures carry the solver's own status.
"""

from __future__ import annotations

import difflib
from collections.abc import Iterable
from typing import Any


class CtbcError(Exception):
    """Base class of every error raised on purpose by this library."""


class InvalidValueError(CtbcError, ValueError):
    """A value outside its valid range.

    Attributes:
        field: Name of the offending field or argument (e.g. ``"wheel_radius"``).
        value: The value that was given.
        valid: Human-readable valid range (e.g. ``"> 0 m"``).
        fix: How to fix it.
    """

    def __init__(self, field: str, value: Any, valid: str, fix: str = "") -> None:
        self.field = field
        self.value = value
        self.valid = valid
        self.fix = fix
        message = f"{field}={value!r} is invalid: expected {valid}"
        if fix:
            message += f"; {fix}"
        super().__init__(message)


class UnknownNameError(CtbcError, KeyError):
    """A name (robot, field, joint, terrain, ...) that is not one of the valid ones.

    Attributes:
        kind: What was being named (``"robot"``, ``"RobotSpec field"``, ``"joint"``).
        name: The unknown name.
        valid_names: The names that would have been accepted.
    """

    def __init__(self, kind: str, name: str, valid_names: Iterable[str]) -> None:
        self.kind = kind
        self.name = name
        self.valid_names = sorted(valid_names)
        close = difflib.get_close_matches(name, self.valid_names, n=3)
        hint = f" (did you mean {', '.join(close)}?)" if close else ""
        listed = ", ".join(self.valid_names)
        if len(listed) > 600:
            listed = listed[:600] + ", ..."
        super().__init__(f"unknown {kind} {name!r}{hint}; valid: {listed}")

    def __str__(self) -> str:
        # KeyError quotes its argument; print the message as written.
        return str(self.args[0])


class LegCannotReachGroundError(InvalidValueError):
    """A leg whose wheel is not the lowest point of the robot at its default pose."""


class SolverError(CtbcError):
    """A numerical solver did not return a usable solution.

    Attributes:
        solver: Solver name (``"ipopt"``, ``"osqp"``).
        status: The solver's own status string.
    """

    def __init__(self, solver: str, status: str, detail: str = "") -> None:
        self.solver = solver
        self.status = status
        message = f"{solver} failed with status {status!r}"
        if detail:
            message += f": {detail}"
        super().__init__(message)
