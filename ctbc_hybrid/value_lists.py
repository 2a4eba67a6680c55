"""Lists of numbers given as text (``--heights``, ``--speeds``, ``--wheel-radii``), parsed once.

Every command reads such a list with :func:`parse_values` (or :func:`parse_heights` for step
heights and pit depths): comma-separated items, each a number or an inclusive ``LO:HI:STEP``
range, so ``0.08,0.15``, ``0.05:0.25:0.025`` and ``0.05:0.10:0.05,0.2`` mean the same to
``ctbc eval``, ``ctbc compare``, ``ctbc jig compare``, ``ctbc profile table``, ``ctbc deploy
compare`` and ``ctbc results``. Bad text raises :class:`~models.errors.InvalidValueError` naming
the option, the text, the valid form or range and a fix. :func:`check_heights` is the same range
check for heights that a library function is given as numbers.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

from models.errors import InvalidValueError

#: Step heights and pit depths lie in this open interval [m].
HEIGHT_RANGE = (0.0, 1.0)
#: The longest list one option may expand to (a range with too small a STEP).
MAX_VALUES = 200


def parse_values(
    option: str,
    text: str,
    *,
    low: float = -math.inf,
    high: float = math.inf,
    what: str = "values",
    unit: str = "",
    example: str = "0.08,0.15",
    count: int | None = None,
) -> tuple[float, ...]:
    """Comma-separated numbers and ``LO:HI:STEP`` ranges (inclusive) as finite floats.

    Args:
        option: The option named in errors, e.g. ``"--heights"``.
        text: The option's text.
        low: Every value must be > ``low`` (when finite).
        high: Every value must be < ``high`` (when finite).
        what: What the values are, for errors (``"step heights"``).
        unit: Their unit, for errors (``"m"``).
        example: A valid text, for errors.
        count: The exact number of values required (``None``: one or more).

    Raises:
        InvalidValueError: An item that is no number or range, a range with ``LO > HI`` or
            ``STEP <= 0``, more than :data:`MAX_VALUES` values, a value that is not finite or
            lies outside (``low``, ``high``), or not ``count`` values.
    """
    fix = f"e.g. {option} {example}"
    values: list[float] = []
    for item in text.split(","):
        try:
            parts = [float(p) for p in item.split(":")]
        except ValueError:
            raise InvalidValueError(
                option, text, "comma-separated numbers or LO:HI:STEP ranges", fix
            ) from None
        if not all(math.isfinite(p) for p in parts):
            raise InvalidValueError(option, text, "finite numbers", fix)
        if len(parts) == 1:
            values += parts
            continue
        if len(parts) != 3 or parts[2] <= 0 or parts[1] < parts[0]:
            raise InvalidValueError(option, text, "LO:HI:STEP with LO <= HI and STEP > 0", fix)
        lo, hi, step = parts
        n = math.floor((hi - lo) / step + 1e-9) + 1
        if len(values) + n > MAX_VALUES:
            raise InvalidValueError(
                option, text, f"at most {MAX_VALUES} values", "use a larger STEP"
            )
        values += [round(lo + i * step, 10) for i in range(n)]
    if len(values) > MAX_VALUES:
        raise InvalidValueError(option, text, f"at most {MAX_VALUES} values")
    if count is not None and len(values) != count:
        raise InvalidValueError(option, text, f"{count} comma-separated numbers", fix)
    _check_range(option, text, values, low, high, what, unit, fix)
    return tuple(values)


def parse_heights(option: str, text: str) -> tuple[float, ...]:
    """Step heights (or pit depths) [m] in :data:`HEIGHT_RANGE`, as :func:`parse_values` reads.

    Raises:
        InvalidValueError: As :func:`parse_values`, with the range ``(0, 1) m``.
    """
    low, high = HEIGHT_RANGE
    return parse_values(option, text, low=low, high=high, what="step heights", unit="m")


def check_heights(field: str, heights: Sequence[float]) -> None:
    """The range check of :func:`parse_heights` on numbers: one or more, finite, in (0, 1) m.

    Raises:
        InvalidValueError: None given, or a height outside :data:`HEIGHT_RANGE`.
    """
    text = ",".join(repr(float(h)) for h in heights)
    if not heights:
        raise InvalidValueError(field, text, "one step height or more [m]", "e.g. 0.08,0.15")
    low, high = HEIGHT_RANGE
    _check_range(field, text, heights, low, high, "step heights", "m", "e.g. 0.08,0.15")


def _check_range(
    option: str,
    text: str,
    values: Sequence[float],
    low: float,
    high: float,
    what: str,
    unit: str,
    fix: str,
) -> None:
    inside = all(math.isfinite(v) and low < v < high for v in values)
    if inside:
        return
    if math.isfinite(low) and math.isfinite(high):
        valid = f"{what} in ({low:g}, {high:g}) {unit}"
    elif math.isfinite(low):
        valid = f"{what} > {low:g} {unit}"
    elif math.isfinite(high):
        valid = f"{what} < {high:g} {unit}"
    else:
        valid = f"finite {what}"
    raise InvalidValueError(option, text, valid.rstrip(), fix)


def parse_seeds(flag: str, text: str) -> tuple[int, ...]:
    """``"0,1,2"`` -> ``(0, 1, 2)``.

    Raises:
        InvalidValueError: Not comma-separated integers >= 0, or a seed given twice.
    """
    try:
        seeds = tuple(int(part) for part in text.split(","))
    except ValueError:
        raise InvalidValueError(
            flag, text, "comma-separated integers", f"e.g. {flag} 0,1"
        ) from None
    if any(s < 0 for s in seeds):
        raise InvalidValueError(flag, text, "seeds >= 0")
    if len(set(seeds)) != len(seeds):
        raise InvalidValueError(flag, text, "distinct seeds", "each seed once")
    return seeds
