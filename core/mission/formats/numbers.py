"""Numbers in mission text files: one way to read them, one way to write them.

`format_number` writes the shortest text that reads back as the same float (Python's
repr), without a trailing ".0" on whole numbers, and "nan" for NaN; reading that text
back gives the same float, so our writers are byte-for-byte stable.
"""

from __future__ import annotations

import math

from core.errors import MissionFileError


def format_number(value: float) -> str:
    if math.isnan(value):
        return "nan"
    if float(value).is_integer() and abs(value) < 2**53:
        return str(int(value))
    return repr(float(value))


def json_number(value: float) -> float | int | None:
    """A float as JSON wants it: whole numbers as integers, NaN as null (QGC's way)."""
    if math.isnan(value):
        return None
    if float(value).is_integer() and abs(value) < 2**53:
        return int(value)
    return float(value)


def parse_float(text: str, *, field: str) -> float:
    try:
        return float(text)
    except ValueError:
        raise MissionFileError(f"{text!r} is not a number", field=field) from None


def parse_int(text: str, *, field: str) -> int:
    try:
        return int(text)
    except ValueError:
        raise MissionFileError(f"{text!r} is not an integer", field=field) from None


def parse_flag(text: str, *, field: str) -> bool:
    value = parse_int(text, field=field)
    if value not in (0, 1):
        raise MissionFileError(f"{text!r} must be 0 or 1", field=field)
    return value == 1
