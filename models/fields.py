"""Typed parsing of ``FIELD=VALUE`` strings into dataclass fields (CLI ``--set``, ``--param``).

Supports ``float``, ``int``, ``str`` and fixed-length ``tuple[float, ...]`` fields; values of the
wrong type raise :class:`~models.errors.InvalidValueError` naming the field and the expected form.
"""

from __future__ import annotations

import dataclasses
import typing
from typing import Any

from models.errors import InvalidValueError, UnknownNameError


def coerce(cls: type, name: str, value: Any) -> Any:
    """Convert a JSON or command-line ``value`` to the type of field ``name`` of ``cls``."""
    hint = typing.get_type_hints(cls)[name]
    try:
        if hint is float or hint is int:
            if isinstance(value, bool):
                raise TypeError
            if hint is int:
                if isinstance(value, float) and not value.is_integer():
                    raise TypeError
                return int(value)
            return float(value)
        if hint is str:
            if not isinstance(value, str):
                raise TypeError
            return value
        n = len(typing.get_args(hint))
        if isinstance(value, str):
            parts = [p for p in value.replace("(", "").replace(")", "").split(",") if p.strip()]
        else:
            parts = list(value)
        if len(parts) != n:
            raise TypeError
        return tuple(float(p) for p in parts)
    except (TypeError, ValueError):
        kind = {float: "a number", int: "an integer", str: "a string"}.get(hint, "")
        if not kind:
            n = len(typing.get_args(hint))
            kind = f"{n} comma-separated numbers (e.g. {','.join(['0.1'] * n)})"
        raise InvalidValueError(name, value, kind) from None


def parse_assignments(
    cls: type, assignments: list[str] | tuple[str, ...], *, what: str, option: str
) -> dict[str, Any]:
    """Parse ``["a=1", "b=0.1,0.2"]`` into typed values of the fields of dataclass ``cls``.

    Args:
        cls: The dataclass whose fields are set.
        assignments: ``FIELD=VALUE`` strings.
        what: How to name the fields in errors (``"RobotSpec field"``).
        option: The command-line option, for the error message (``"--set"``).

    Raises:
        InvalidValueError: An item without ``=`` or a value of the wrong type.
        UnknownNameError: A name that is not a field of ``cls``.
    """
    names = [f.name for f in dataclasses.fields(cls)]
    result: dict[str, Any] = {}
    for item in assignments:
        if "=" not in item:
            raise InvalidValueError(option, item, "FIELD=VALUE", f"e.g. {option} {names[0]}=...")
        key, value = (s.strip() for s in item.split("=", 1))
        if key not in names:
            raise UnknownNameError(what, key, names)
        result[key] = coerce(cls, key, value)
    return result
