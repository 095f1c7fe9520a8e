"""Declared parameter checks for the library's estimators (numpy only, no framework).

``check_number`` accepts every real number type -- Python's and numpy's
(``np.float32(1.65)``) -- and refuses bools, strings and non-finite values, so
that a wrong parameter fails in the constructor with a message naming it,
never later inside numpy.
"""

from __future__ import annotations

import math
import numbers

import numpy as np

from .errors import InputError

__all__ = ["check_number", "check_choice", "check_fields"]


def check_number(
    name: str,
    value,
    low: float | None = None,
    high: float | None = None,
    *,
    low_open: bool = False,
    integer: bool = False,
) -> float | int:
    """``value`` as a Python float (or int with ``integer``), within [low, high] (``low_open``: > low).

    Raises:
        InputError: not a real number (bools refused), not finite, not whole
            when ``integer``, or out of range; the message names ``name``.
    """
    if isinstance(value, bool | np.bool_) or not isinstance(value, numbers.Real):
        raise InputError(f"{name} must be a number, got {value!r} ({type(value).__name__})")
    number = float(value)
    if not math.isfinite(number):
        raise InputError(f"{name} must be finite, got {value!r}")
    if integer:
        if number != int(number):
            raise InputError(f"{name} must be a whole number, got {value!r}")
        number = int(number)
    if low is not None and (number <= low if low_open else number < low):
        raise InputError(f"{name} must be {'>' if low_open else '>='} {low}, got {value!r}")
    if high is not None and number > high:
        raise InputError(f"{name} must be <= {high}, got {value!r}")
    return number


def check_choice(name: str, value, choices: tuple) -> str:
    if value not in choices:
        raise InputError(f"{name} must be one of {', '.join(map(repr, choices))}, got {value!r}")
    return value


def check_fields(obj, ranges) -> None:
    """Check (and normalise to Python numbers) a frozen dataclass's fields by declaration.

    ``ranges``: (field, low, high, low_open, integer) tuples, one per numeric field.
    """
    for name, low, high, low_open, integer in ranges:
        value = check_number(name, getattr(obj, name), low, high, low_open=low_open, integer=integer)
        object.__setattr__(obj, name, value)
