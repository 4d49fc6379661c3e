"""Checks of single input values.  Each raises :class:`~dem.errors.InputError` with a one-line
message that names the parameter and its allowed range, and returns the value in its canonical type."""
from __future__ import annotations

import math
import numbers
import os

from .errors import InputError


def _number(name: str, value) -> float:
    try:
        return float(value)
    except (TypeError, ValueError):
        raise InputError(f"{name} must be a number, got {value!r}") from None


def finite(name: str, value) -> float:
    """``value`` as a finite float."""
    v = _number(name, value)
    if not math.isfinite(v):
        raise InputError(f"{name} must be a finite number, got {value!r}")
    return v


def positive(name: str, value, allow_zero: bool = False) -> float:
    """``value`` as a finite float > 0 (>= 0 with ``allow_zero``)."""
    v = _number(name, value)
    if not math.isfinite(v) or v < 0 or (v == 0 and not allow_zero):
        bound = ">= 0" if allow_zero else "> 0"
        raise InputError(f"{name} must be a finite number {bound}, got {value!r}")
    return v


def count(name: str, value, minimum: int = 1) -> int:
    """``value`` as an int >= ``minimum`` (bools and floats are refused, even 3.0)."""
    if isinstance(value, bool) or not isinstance(value, numbers.Integral) or value < minimum:
        raise InputError(f"{name} must be an integer >= {minimum}, got {value!r}")
    return int(value)


def seed(value) -> int:
    """A random seed: an int >= 0."""
    return count("seed", value, minimum=0)


def jobs(value) -> int:
    """A number of worker processes: ``None`` means one per core, else an int >= 1."""
    if value is None:
        return os.cpu_count() or 1
    return count("jobs", value)
