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


def count(name: str, value, minimum: int = 1, maximum: int | None = None) -> int:
    """``value`` as an int >= ``minimum`` (and <= ``maximum``; bools and floats are refused, even 3.0)."""
    if (isinstance(value, bool) or not isinstance(value, numbers.Integral) or value < minimum
            or (maximum is not None and value > maximum)):
        bound = f">= {minimum}" if maximum is None else f"in [{minimum}, {maximum}]"
        raise InputError(f"{name} must be an integer {bound}, got {value!r}")
    return int(value)


def in_range(name: str, value, lo: float, hi: float, lo_open: bool = False, unit: str = "",
             scale: float = 1.0) -> float:
    """``value`` as a finite float in [lo, hi] ((lo, hi] with ``lo_open``), ``lo`` and ``hi`` given in
    units ``unit`` of ``scale``: the message names the range both ways (``(2 D, 1000 D] = (2, 1000]``)."""
    try:
        v = finite(name, value)
    except InputError:
        v = None
    a, b = lo * scale, hi * scale
    if v is None or not (a < v if lo_open else a <= v) or not v <= b:
        left = "(" if lo_open else "["
        rng = f"{left}{a:g}, {b:g}]"
        if unit:
            rng = f"{left}{lo:g} {unit}, {hi:g} {unit}] = {rng}"
        got = repr(value) if v is None else f"{v:g}"
        raise InputError(f"{name} must be a finite number in {rng}, got {got}")
    return v


def seed(value) -> int:
    """A random seed: an int >= 0."""
    return count("seed", value, minimum=0)


def jobs(value) -> int:
    """A number of worker processes: ``None`` means one per core, else an int >= 1."""
    if value is None:
        return os.cpu_count() or 1
    return count("jobs", value)
