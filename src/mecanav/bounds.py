"""Ranges of configuration fields, declared once next to the field in its metadata.

A config dataclass declares a numeric field's range and unit with :func:`bounded`::

    duration_s: float | None = bounded(None, "(0, 3600]", "s")
    \"\"\"Longest simulated time [s].\"\"\"

The interval is written as in mathematics: ``(`` and ``)`` exclude the end, ``[`` and ``]``
include it, ``inf`` leaves a side unbounded (values must still be finite). A tuple field's
range applies to each of its numbers. The scenario validator reads the ranges of any dataclass
generically (:func:`field_bounds`), :func:`check_bounds` lets a dataclass check its own fields
in ``__post_init__``, and :func:`bounds_table` lists them for documentation and ``mecanav
methods``.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Iterator
from dataclasses import dataclass
from typing import Any

import numpy as np

BOUNDS_KEY = "bounds"
"""Key of the :class:`Bounds` in a field's metadata."""


@dataclass(frozen=True)
class Bounds:
    """A closed, open or half-open interval of allowed values, and their unit."""

    lo: float
    """Lower end (``-inf``: none)."""
    hi: float
    """Upper end (``inf``: none)."""
    lo_open: bool = False
    """The lower end itself is excluded."""
    hi_open: bool = False
    """The upper end itself is excluded."""
    unit: str = ""
    """Unit of the value (SI), e.g. "m", "s", "rad/s"; empty for a pure number."""
    text: str = dataclasses.field(default="", compare=False)
    """The interval as declared, e.g. ``"(0, 3600]"`` (empty: formatted from the ends)."""

    @classmethod
    def parse(cls, interval: str, unit: str = "") -> Bounds:
        """Bounds from an interval such as ``"(0, 3600]"`` or ``"[0, inf)"``.

        Raises:
            ValueError: if ``interval`` is not of that form or its ends are out of order.
        """
        text = interval.strip()
        if len(text) < 5 or text[0] not in "([" or text[-1] not in ")]" or "," not in text:
            raise ValueError(f"bounds: not an interval like '(0, 1]' (got {interval!r})")
        lo_text, hi_text = text[1:-1].split(",", 1)
        lo, hi = float(lo_text), float(hi_text)
        if math.isnan(lo) or math.isnan(hi) or not lo <= hi:
            raise ValueError(f"bounds: ends out of order (got {interval!r})")
        return cls(lo, hi, text[0] == "(", text[-1] == ")", unit, text)

    def contains(self, value: float) -> bool:
        """Whether ``value`` is finite and inside the interval."""
        if not math.isfinite(value):
            return False
        above = value > self.lo if self.lo_open else value >= self.lo
        below = value < self.hi if self.hi_open else value <= self.hi
        return above and below

    def interval(self) -> str:
        """The interval as text, e.g. ``"(0, 3600]"``."""
        if self.text:
            return self.text
        return f"{'(' if self.lo_open else '['}{_num(self.lo)}, {_num(self.hi)}{')' if self.hi_open else ']'}"

    def describe(self) -> str:
        """The interval with its unit, e.g. ``"(0, 3600] s"``."""
        return f"{self.interval()} {self.unit}".rstrip()

    def problem(self, value: float) -> str:
        """What is wrong with ``value`` (which :meth:`contains` rejects), for an error message."""
        return f"must be finite and in {self.interval()} (got {_num(value)})"


def _num(value: float) -> str:
    if isinstance(value, int) and not isinstance(value, bool):
        return str(value)
    if math.isinf(value):
        return "inf" if value > 0 else "-inf"
    return f"{value:g}"


def bounded(
    default: Any = dataclasses.MISSING,
    interval: str = "(-inf, inf)",
    unit: str = "",
    *,
    default_factory: Any = dataclasses.MISSING,
) -> Any:
    """A dataclass field whose value (or each number of a tuple value) lies in ``interval``.

    Args:
        default: The field's default (omit for a required field).
        interval: Allowed values, e.g. ``"(0, 3600]"`` (see the module docstring).
        unit: SI unit of the value, shown with the range.
        default_factory: As for :func:`dataclasses.field`.

    Returns:
        A :func:`dataclasses.field` carrying the :class:`Bounds` in its metadata.
    """
    meta = {BOUNDS_KEY: Bounds.parse(interval, unit)}
    if default_factory is not dataclasses.MISSING:
        return dataclasses.field(default_factory=default_factory, metadata=meta)
    return dataclasses.field(default=default, metadata=meta)


def field_bounds(cls: Any, name: str) -> Bounds | None:
    """The declared range and unit of field ``name`` of dataclass ``cls``, or None."""
    for f in dataclasses.fields(cls):
        if f.name == name:
            return f.metadata.get(BOUNDS_KEY)
    raise KeyError(f"{getattr(cls, '__name__', cls)} has no field {name!r}")


def bounds_table(cls: Any) -> dict[str, Bounds]:
    """Every bounded field of dataclass ``cls``: name -> :class:`Bounds`, in field order."""
    return {
        f.name: f.metadata[BOUNDS_KEY] for f in dataclasses.fields(cls) if BOUNDS_KEY in f.metadata
    }


def numbers(value: Any) -> Iterator[tuple[str, float]]:
    """(index suffix, number) of every int or float in a value, a tuple or nested tuples."""
    if isinstance(value, bool):
        return
    if isinstance(value, int | float):
        yield "", value
    elif isinstance(value, tuple | list):
        for i, item in enumerate(value):
            for suffix, number in numbers(item):
                yield f"[{i}]{suffix}", number


def bound_problem(bounds: Bounds, value: Any) -> tuple[str, str] | None:
    """(index suffix, problem) for the first number of ``value`` outside ``bounds``, or None."""
    if isinstance(value, tuple | list) and len(value) > 8:
        try:  # a long rectangular list of numbers: check it at once
            arr = np.asarray(value, dtype=float)
        except (ValueError, TypeError, OverflowError):
            arr = None
        if arr is not None and arr.dtype == float:
            inside = np.isfinite(arr) & (arr > bounds.lo if bounds.lo_open else arr >= bounds.lo)
            inside &= arr < bounds.hi if bounds.hi_open else arr <= bounds.hi
            if inside.all():
                return None
            index = np.argwhere(~inside)[0]
            value = arr[tuple(index)]
            return "".join(f"[{i}]" for i in index), bounds.problem(float(value))
    for suffix, number in numbers(value):
        if not bounds.contains(number):
            return suffix, bounds.problem(number)
    return None


def check_bounds(obj: Any) -> None:
    """Raise ValueError naming the first bounded field of dataclass ``obj`` out of its range.

    Raises:
        ValueError: ``"name: must be finite and in (lo, hi] (got value)"``.
    """
    for f in dataclasses.fields(obj):
        bounds = f.metadata.get(BOUNDS_KEY)
        if bounds is None:
            continue
        found = bound_problem(bounds, getattr(obj, f.name))
        if found is not None:
            raise ValueError(f"{f.name}{found[0]}: {found[1]}")
