"""What can be chosen by name: every registry's methods with their options, defaults and units.

``mecanav methods`` prints this table (in the spirit of Gymnasium's ``pprint_registry``). The
description of an option is the docstring written under its field; its unit comes from the
field's metadata (``metadata={"unit": ...}``) or, failing that, from the suffix of its name
(``_m`` metres, ``_s`` seconds, ``_m_s`` metres per second, ...); its valid range from the
field's metadata (``metadata={"range": (lo, hi)}``) where one is declared.
"""

from __future__ import annotations

import ast
import dataclasses
import importlib
import inspect
import itertools
import textwrap
from dataclasses import dataclass
from functools import cache
from typing import Any

from mecanav.registry import REGISTRIES

PLUGIN_PACKAGES = (
    "mecanav.control.registry",
    "mecanav.sensing",
    "mecanav.perception",
    "mecanav.planning.avoidance",
    "mecanav.scenario.families",
)
"""Packages whose import registers the built-in methods of each kind."""

UNIT_SUFFIXES = (
    ("_n_s_m", "N s/m"),
    ("_nm_s_rad", "N m s/rad"),
    ("_m_s2", "m/s²"),
    ("_rad_s2", "rad/s²"),
    ("_m_s", "m/s"),
    ("_rad_s", "rad/s"),
    ("_1_s", "1/s"),
    ("_kg_m2", "kg m²"),
    ("_kg", "kg"),
    ("_nm", "N m"),
    ("_deg", "deg"),
    ("_rad", "rad"),
    ("_m", "m"),
    ("_s", "s"),
)
"""Name suffix -> unit, longest first."""


@dataclass(frozen=True)
class OptionInfo:
    """One option of a registered method."""

    name: str
    default: Any
    unit: str
    range: tuple[Any, Any] | None
    doc: str


@dataclass(frozen=True)
class MethodInfo:
    """One registered method: its kind, name, options class and options."""

    kind: str
    name: str
    options_class: str
    options: tuple[OptionInfo, ...]


def load_plugins() -> None:
    """Import every package that registers built-in methods (missing ones are skipped)."""
    for module in PLUGIN_PACKAGES:
        try:
            importlib.import_module(module)
        except ModuleNotFoundError as exc:
            if exc.name is None or not module.startswith(exc.name):
                raise


def unit_of(name: str, metadata: Any = None) -> str:
    """The unit of an option: its metadata's ``unit``, else the one its name's suffix says."""
    if metadata and "unit" in metadata:
        return str(metadata["unit"])
    for suffix, unit in UNIT_SUFFIXES:
        if name.endswith(suffix):
            return unit
    return ""


@cache
def field_docs(cls: type) -> dict[str, str]:
    """The docstrings written under a dataclass's fields (and its bases'), by field name."""
    docs: dict[str, str] = {}
    for klass in reversed(cls.__mro__):
        try:
            source = textwrap.dedent(inspect.getsource(klass))
        except (OSError, TypeError):
            continue
        body = ast.parse(source).body
        if not body or not isinstance(body[0], ast.ClassDef):
            continue
        stmts = body[0].body
        for stmt, nxt in itertools.pairwise(stmts):
            if (
                isinstance(stmt, ast.AnnAssign)
                and isinstance(stmt.target, ast.Name)
                and isinstance(nxt, ast.Expr)
                and isinstance(nxt.value, ast.Constant)
                and isinstance(nxt.value.value, str)
            ):
                docs[stmt.target.id] = " ".join(nxt.value.value.split())
    return docs


def _default(f: dataclasses.Field) -> Any:
    if f.default is not dataclasses.MISSING:
        return f.default
    if f.default_factory is not dataclasses.MISSING:
        return f.default_factory()
    return None


def options_of(cls: type) -> tuple[OptionInfo, ...]:
    """The options of an options dataclass (empty for a class that is not a dataclass)."""
    if not dataclasses.is_dataclass(cls):
        return ()
    docs = field_docs(cls)
    return tuple(
        OptionInfo(
            name=f.name,
            default=_default(f),
            unit=unit_of(f.name, f.metadata),
            range=tuple(f.metadata["range"]) if "range" in f.metadata else None,
            doc=docs.get(f.name, ""),
        )
        for f in dataclasses.fields(cls)
        if f.init
    )


def all_methods(kinds: tuple[str, ...] | None = None) -> list[MethodInfo]:
    """Every registered method of every kind (or of ``kinds``), in registry order, names sorted."""
    load_plugins()
    out = []
    for kind, registry in REGISTRIES.items():
        if kinds is not None and kind not in kinds:
            continue
        for name in registry.names():
            cls = registry.entry(name).options
            out.append(MethodInfo(kind, name, cls.__name__, options_of(cls)))
    return out


def kinds() -> tuple[str, ...]:
    """Every kind of method that has a registry."""
    load_plugins()
    return tuple(REGISTRIES)


def method_table(info: MethodInfo, fmt: Any) -> Any:
    """A rich table of one method's options; ``fmt`` formats a value for a cell."""
    from rich.table import Table

    table = Table(
        title=f"{info.kind} {info.name!r} ({info.options_class})",
        title_justify="left",
        show_header=bool(info.options),
        header_style="bold",
    )
    for column in ("option", "default", "unit", "range", "description"):
        table.add_column(column, overflow="fold")
    for o in info.options:
        rng = "" if o.range is None else f"[{fmt(o.range[0])}, {fmt(o.range[1])}]"
        table.add_row(o.name, fmt(o.default), o.unit, rng, o.doc)
    if not info.options:
        table.add_row("(no options)", "", "", "", "")
    return table
