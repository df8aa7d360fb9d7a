"""Overrides from the command line: ``--set section.key=value``, typed and validated like a file.

A value is read as a TOML value (``0.3``, ``true``, ``[1, 2]``, ``"text"``); anything that is
not one (``kalman``) is taken as a bare string. The overrides are then applied to a validated
:class:`~mecanav.scenario.config.Scenario` section by section through the same builders as the
scenario file, so a wrong type, an out-of-range value or an unknown key fails the same way:
one :class:`~mecanav.scenario.validate.ConfigError` naming ``section.key``, an unknown key with
the nearest valid one.

Sections: ``simulation`` (and its ``initial_pose``), ``robot``, ``controller`` (and its
``reallocation`` table: ``controller.reallocation.min_fit=0.8``), ``path``, ``sonar`` (and its
``layout``/``mount_radius_m``), ``perception``, ``avoidance``, ``planner``, ``health``.
In ``controller`` and ``avoidance`` a ``method`` key changes the method (its options start
from their defaults) and every other key is one of the method's options. Obstacles are not
set this way.
"""

from __future__ import annotations

import dataclasses
import tomllib
from collections.abc import Iterable, Mapping
from typing import Any

from mecanav.control.registry import controller_entry
from mecanav.planning.avoidance.base import planner_entry
from mecanav.scenario.config import Scenario
from mecanav.scenario.validate import ConfigError, build, check_keys, coerce, unknown_key_error
from mecanav.sensing.sonar import SonarLayout

Overrides = dict[str, dict[str, Any]]
"""Override values by section, then by key."""

SETTABLE = (
    "simulation", "robot", "controller", "path", "sonar", "perception", "avoidance", "planner",
    "health",
)  # fmt: skip
"""Scenario sections ``--set`` can change."""

METHOD_LOOKUP = {"controller": controller_entry, "avoidance": planner_entry}
"""Sections holding a registered method and its options, with the registry lookup."""


def parse_value(text: str) -> Any:
    """A command-line value as TOML reads it, or the text itself if it is not TOML."""
    try:
        return tomllib.loads(f"v = {text}")["v"]
    except tomllib.TOMLDecodeError:
        return text


def parse_overrides(items: Iterable[str]) -> Overrides:
    """``section.key=value`` strings as {section: {key: value}}; a later key wins.

    Raises:
        ConfigError: for an item that is not of the form section.key=value.
    """
    out: Overrides = {}
    for item in items:
        name, eq, text = item.partition("=")
        section, dot, key = name.strip().partition(".")
        sub, _, leaf = key.partition(".")
        if not eq or not dot or not section or not sub or (key != sub and not leaf):
            raise ConfigError(f"--set {item!r}: expected section.key=value (e.g. sonar.fov_deg=20)")
        table = out.setdefault(section, {})
        value = parse_value(text.strip())
        if key == sub:
            table[key] = value
        elif isinstance(table.setdefault(sub, {}), dict) and "." not in leaf:
            table[sub][leaf] = value  # a sub-table, such as controller.reallocation.min_fit
        else:
            raise ConfigError(f"--set {item!r}: expected section.key=value (e.g. sonar.fov_deg=20)")
    return out


def _fields_table(obj: Any) -> dict[str, Any]:
    """The init fields of a dataclass instance as a table of its current values."""
    return {f.name: getattr(obj, f.name) for f in dataclasses.fields(obj) if f.init}


def rebuild(obj: Any, table: Mapping[str, Any], where: str) -> Any:
    """``obj`` (a config dataclass) with the keys of ``table`` changed, validated like a file.

    Raises:
        ConfigError: for an unknown key, a wrong type or a value the class rejects.
    """
    cls = type(obj)
    fields = {f.name for f in dataclasses.fields(obj) if f.init and not f.name.startswith("_")}
    check_keys(table, fields, where)
    current = _fields_table(obj)
    objects = {k: v for k, v in current.items() if k not in table and dataclasses.is_dataclass(v)}
    merged = {k: v for k, v in current.items() if k not in objects} | dict(table)
    built = build(cls, merged, where)
    try:
        return dataclasses.replace(built, **objects) if objects else built
    except ValueError as exc:
        raise ConfigError(f"{where}.{exc}") from exc


def _method_section(config: Any, table: Mapping[str, Any], where: str) -> Any:
    """A ``[controller]``/``[avoidance]`` config with its method and/or options changed."""
    table = dict(table)
    for name, sub in list(table.items()):  # a sub-table of the section, not of its options
        if isinstance(sub, dict) and dataclasses.is_dataclass(getattr(config, name, None)):
            table.pop(name)
            value = rebuild(getattr(config, name), sub, f"{where}.{name}")
            config = dataclasses.replace(config, **{name: value})
    method = config.method
    options = config.options
    if "method" in table:
        method = coerce(str, table.pop("method"), f"{where}.method")
        try:
            entry = METHOD_LOOKUP[where](method)
        except ValueError as exc:
            raise ConfigError(f"{where}.{exc}") from exc
        if method != config.method:
            options = build(entry.options, {}, where)
    if table and not dataclasses.fields(options):
        key = next(iter(table))
        raise ConfigError(f"{where}.{key}: the {where} method {method!r} has no options")
    options = rebuild(options, table, where) if table else options
    return dataclasses.replace(config, method=method, options=options)


def _sonar(config: Any, table: Mapping[str, Any]) -> Any:
    """``[sonar]`` changed; ``layout`` is [[mount_deg, pointing_deg], ...] as in a file."""
    table = dict(table)
    layout = table.pop("layout", None)
    radius = table.pop("mount_radius_m", None)
    if layout is not None or radius is not None:
        current = config.layout
        r = (
            current.mount_radius_m
            if radius is None
            else coerce(float, radius, "sonar.mount_radius_m")
        )
        pairs = None
        if layout is not None:
            pairs = coerce(tuple[tuple[float, float], ...], layout, "sonar.layout")
        try:
            if pairs is None:
                new = dataclasses.replace(current, mount_radius_m=r)
            else:
                new = SonarLayout.from_degrees(pairs, r)
            config = dataclasses.replace(config, layout=new)
        except ValueError as exc:
            raise ConfigError(f"sonar.layout: {exc}") from exc
    return rebuild(config, table, "sonar") if table else config


def _perception(config: Any, table: Mapping[str, Any]) -> Any:
    """``[perception]`` changed (shared settings and the tracker's options in one flat table),
    parsed and checked like the file's table."""
    from mecanav.scenario.config import _perception as parse_perception

    flat = {f.name: getattr(config, f.name) for f in dataclasses.fields(config)}
    flat.pop("options", None)
    if table.get("method", config.method) == config.method:
        flat |= {
            f.name: getattr(config.options, f.name) for f in dataclasses.fields(config.options)
        }
    return parse_perception(flat | dict(table))


def _simulation(scenario: Scenario, table: Mapping[str, Any]) -> Scenario:
    table = dict(table)
    pose = scenario.initial_pose
    if "initial_pose" in table:
        pose = coerce(
            tuple[float, float, float], table.pop("initial_pose"), "simulation.initial_pose"
        )
    sim = rebuild(scenario.simulation, table, "simulation") if table else scenario.simulation
    return dataclasses.replace(scenario, simulation=sim, initial_pose=pose)


def apply_section(scenario: Scenario, section: str, table: Mapping[str, Any]) -> Scenario:
    """``scenario`` with one section's keys changed.

    Raises:
        ConfigError: for a section that cannot be set, an unknown key or a bad value.
    """
    if section == "obstacles":
        raise ConfigError("obstacles: cannot be set with --set; edit the scenario file")
    if section not in SETTABLE:
        raise unknown_key_error("", section, SETTABLE)
    if section == "simulation":
        return _simulation(scenario, table)
    current = getattr(scenario, section)
    if section in METHOD_LOOKUP:
        value = _method_section(current, table, section)
    elif section == "sonar":
        value = _sonar(current, table)
    elif section == "perception":
        value = _perception(current, table)
    else:
        value = rebuild(current, table, section)
    return dataclasses.replace(scenario, **{section: value})


def apply_overrides(scenario: Scenario, overrides: Mapping[str, Mapping[str, Any]]) -> Scenario:
    """``scenario`` with every section of ``overrides`` applied, in order.

    Raises:
        ConfigError: naming ``--set section.key`` for the first bad override.
    """
    for section, table in overrides.items():
        try:
            scenario = apply_section(scenario, section, table)
        except ConfigError as exc:
            raise ConfigError(f"--set {exc}") from exc
    return scenario


def with_methods(scenario: Scenario, avoidance: str | None, perception: str | None) -> Scenario:
    """``scenario`` with another avoidance method and/or tracker (default options).

    Raises:
        ConfigError: for an unregistered name.
    """
    if avoidance is not None and avoidance != scenario.avoidance.method:
        config = _method_section(scenario.avoidance, {"method": avoidance}, "avoidance")
        scenario = dataclasses.replace(scenario, avoidance=config)
    if perception is not None and perception != scenario.perception.method:
        from mecanav.perception.config import perception_config

        default = perception_config(method=perception)
        config = dataclasses.replace(
            scenario.perception, method=perception, options=default.options
        )
        scenario = dataclasses.replace(scenario, perception=config)
    return scenario


__all__ = [
    "SETTABLE",
    "Overrides",
    "apply_overrides",
    "apply_section",
    "parse_overrides",
    "parse_value",
    "rebuild",
    "with_methods",
]
