"""Build frozen config dataclasses from TOML tables, with errors that name the field.

Every error is a :class:`ConfigError` whose message reads ``section.field: what is wrong``;
an unknown key suggests the nearest valid one. Every number must be finite, and within the
range its field declares (:mod:`mecanav.bounds`); the class's own checks run first.
"""

from __future__ import annotations

import dataclasses
import difflib
import math
import types
import typing
from collections.abc import Iterable, Mapping
from typing import Any, TypeVar

from mecanav.bounds import BOUNDS_KEY, Bounds, bound_problem, numbers

T = TypeVar("T")


class ConfigError(ValueError):
    """A scenario value is missing, unknown, of the wrong type or out of range."""


METHOD_WORDS = ("tracker", "planner", "controller", "algorithm", "type", "kind", "name")
"""Words a user may write for the ``method`` key of a table that chooses a method by name."""


def unknown_key_error(where: str, key: str, valid: Iterable[str]) -> ConfigError:
    """The error for ``key`` not being one of ``valid``, with the nearest suggestion (a word
    for the method, such as ``tracker``, suggests ``method`` where the table has one)."""
    valid = sorted(valid)
    near = difflib.get_close_matches(key, valid, n=1, cutoff=0.5)
    if key.lower() in METHOD_WORDS and "method" in valid:
        near = ["method"]
    hint = f"; did you mean {near[0]!r}?" if near else f" (valid keys: {', '.join(valid)})"
    return ConfigError(f"{_join(where, key)}: unknown key{hint}")


def check_keys(table: Mapping[str, Any], valid: Iterable[str], where: str) -> None:
    """Raise for the first key of ``table`` that is not in ``valid``."""
    valid = set(valid)
    for key in table:
        if key not in valid:
            raise unknown_key_error(where, key, valid)


def _join(where: str, key: str) -> str:
    return f"{where}.{key}" if where else key


def _describe(value: Any) -> str:
    return f"{type(value).__name__} {value!r}"


def coerce(hint: Any, value: Any, where: str) -> Any:
    """Check ``value`` against the type ``hint`` and convert lists to tuples."""
    origin = typing.get_origin(hint)
    args = typing.get_args(hint)
    if origin in (typing.Union, types.UnionType):
        if value is None and type(None) in args:
            return None
        inner = [a for a in args if a is not type(None)]
        errors = []
        for a in inner:
            try:
                return coerce(a, value, where)
            except ConfigError as exc:
                errors.append(exc)
        raise errors[0]
    if origin is typing.Literal:
        if value not in args:
            raise ConfigError(f"{where}: must be one of {list(args)} (got {value!r})")
        return value
    if origin is tuple:
        return _coerce_tuple(args, value, where)
    return _coerce_scalar(hint, value, where)


def _is_number(v: Any) -> bool:
    return type(v) is float or (type(v) is int and abs(v) < 2**63)


def _float_pairs(args: tuple, value: list | tuple) -> tuple | None:
    """``value`` as a tuple of float pairs when ``args`` asks for one and it is one, else None
    (a fast path for long point lists; anything else takes the general path)."""
    if args != (tuple[float, float], Ellipsis):
        return None
    if all(
        isinstance(v, list | tuple) and len(v) == 2 and _is_number(v[0]) and _is_number(v[1])
        for v in value
    ):
        return tuple((float(a), float(b)) for a, b in value)
    return None


def _coerce_tuple(args: tuple, value: Any, where: str) -> tuple:
    if not isinstance(value, list | tuple):
        raise ConfigError(f"{where}: must be a list (got {_describe(value)})")
    pairs = _float_pairs(args, value)
    if pairs is not None:
        return pairs
    if len(args) == 2 and args[1] is Ellipsis:
        return tuple(coerce(args[0], v, f"{where}[{i}]") for i, v in enumerate(value))
    if len(value) != len(args):
        raise ConfigError(f"{where}: must have {len(args)} elements (got {len(value)})")
    return tuple(
        coerce(a, v, f"{where}[{i}]") for i, (a, v) in enumerate(zip(args, value, strict=True))
    )


def _coerce_scalar(hint: Any, value: Any, where: str) -> Any:
    if hint is float:
        if isinstance(value, bool) or not isinstance(value, int | float):
            raise ConfigError(f"{where}: must be a number (got {_describe(value)})")
        try:
            return float(value)
        except OverflowError:
            raise ConfigError(f"{where}: must be finite (got {value})") from None
    if hint is int:
        if isinstance(value, bool) or not isinstance(value, int):
            raise ConfigError(f"{where}: must be an integer (got {_describe(value)})")
        return value
    if hint is bool:
        if not isinstance(value, bool):
            raise ConfigError(f"{where}: must be true or false (got {_describe(value)})")
        return value
    if hint is str:
        if not isinstance(value, str):
            raise ConfigError(f"{where}: must be a string (got {_describe(value)})")
        return value
    if dataclasses.is_dataclass(hint):
        if not isinstance(value, Mapping):
            raise ConfigError(f"{where}: must be a table (got {_describe(value)})")
        return build(hint, value, where)
    return value


def build(cls: type[T], table: Mapping[str, Any], where: str) -> T:
    """Instantiate dataclass ``cls`` from ``table``; errors name ``where.field``.

    Raises:
        ConfigError: for unknown keys, wrong types, or a value the class rejects.
    """
    if not isinstance(table, Mapping):
        raise ConfigError(f"{where}: must be a table (got {_describe(table)})")
    init_fields = {
        f.name: f for f in dataclasses.fields(cls) if f.init and not f.name.startswith("_")
    }
    check_keys(table, init_fields, where)
    for name, f in init_fields.items():
        no_default = f.default is dataclasses.MISSING and f.default_factory is dataclasses.MISSING
        if no_default and name not in table:
            raise ConfigError(f"{_join(where, name)}: required")
    hints = typing.get_type_hints(cls)
    values = {k: coerce(hints[k], v, _join(where, k)) for k, v in table.items()}
    try:
        obj = cls(**values)
    except ConfigError:
        raise
    except (ValueError, TypeError, ArithmeticError) as exc:
        raise ConfigError(prefix(where, str(exc))) from exc
    for k in values:  # the class's own checks came first; then every declared range
        check_range(init_fields[k], getattr(obj, k), _join(where, k))
    return obj


def check_range(f: dataclasses.Field, value: Any, where: str) -> None:
    """Raise if a number in ``value`` is outside the field's declared range, or not finite.

    The range comes from the field's metadata (:func:`mecanav.bounds.bounded`); a field
    without one only needs finite numbers.

    Raises:
        ConfigError: ``"where: must be finite and in (lo, hi] (got value)"``.
    """
    bounds = f.metadata.get(BOUNDS_KEY)
    if bounds is not None:
        found = bound_problem(bounds, value)
        if found is not None:
            raise ConfigError(f"{where}{found[0]}: {found[1]}")
        return
    for suffix, number in numbers(value):
        if not math.isfinite(number):
            raise ConfigError(f"{where}{suffix}: must be finite (got {number})")


def check_number(value: Any, bounds: Bounds, where: str) -> None:
    """Raise ConfigError if a number of ``value`` lies outside ``bounds`` (or is not finite)."""
    found = bound_problem(bounds, value)
    if found is not None:
        raise ConfigError(f"{where}{found[0]}: {found[1]}")


def prefix(where: str, message: str) -> str:
    """Prefix ``message`` (often "field: problem") with the table's location."""
    return f"{where}.{message}" if where else message
