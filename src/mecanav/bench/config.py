"""What a benchmark command asks for, resolved and validated before any work starts.

A :class:`BenchConfig` names the families (with their validated options), the avoidance
methods, the trackers, the number of runs, the seed and the scenario overrides. Every name and
override is checked here, on each family's first episode, so a bad command fails at once with
one line instead of inside a worker.
"""

from __future__ import annotations

import dataclasses
import difflib
import hashlib
import json
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

from mecanav.perception import available_trackers
from mecanav.planning.avoidance import available_planners
from mecanav.planning.avoidance.base import planner_entry
from mecanav.scenario.families import SUITES, available_families, family_entry, make_family
from mecanav.scenario.overrides import SETTABLE, Overrides, apply_overrides, with_methods
from mecanav.scenario.validate import ConfigError, build, unknown_key_error

DEFAULT_PERCEPTION = ("oracle", "kalman")
"""Trackers a benchmark runs by default, those of them that are registered."""
ALL_FAMILIES = "family"
"""``--set family.KEY=VALUE`` sets KEY in every selected family that has it."""


class BenchError(ValueError):
    """A benchmark command that cannot run as given (one line for the user)."""


def canonical_json(value: Any) -> str:
    """JSON with sorted keys and no spaces: equal values give equal text."""
    return json.dumps(value, sort_keys=True, separators=(",", ":"))


def short_hash(text: str) -> str:
    """The first 16 hex digits of the SHA-256 of ``text``."""
    return hashlib.sha256(text.encode("utf-8")).hexdigest()[:16]


@dataclass(frozen=True)
class FamilySetup:
    """One family of a benchmark: its name, options and the hash rows are stored under."""

    name: str
    options: Any
    options_json: str
    """The family's options and the scenario overrides, as canonical JSON."""

    @property
    def options_hash(self) -> str:
        """Hash of ``options_json``: the rows' ``options_hash``."""
        return short_hash(self.options_json)


@dataclass(frozen=True)
class BenchConfig:
    """A resolved benchmark command."""

    families: tuple[FamilySetup, ...]
    methods: tuple[str, ...]
    perceptions: tuple[str, ...]
    runs: int
    seed: int = 0
    overrides: Overrides = field(default_factory=dict)
    """Scenario overrides applied to every episode (avoidance keys to the methods having them)."""

    @property
    def n_episodes(self) -> int:
        """Rows the command asks for."""
        return len(self.families) * len(self.methods) * len(self.perceptions) * self.runs


def _names(given: Sequence[str] | None, available: Sequence[str], what: str) -> tuple[str, ...]:
    """Validated names (duplicates dropped, order kept), or every available one."""
    if not given:
        return tuple(available)
    out: list[str] = []
    for name in given:
        if name not in available:
            near = difflib.get_close_matches(name, available, n=1, cutoff=0.5)
            hint = f"; did you mean {near[0]!r}?" if near else ""
            raise BenchError(
                f"--{what}: unknown name {name!r}{hint} (available: {', '.join(available)})"
            )
        if name not in out:
            out.append(name)
    return tuple(out)


def default_perceptions() -> tuple[str, ...]:
    """The registered ones of DEFAULT_PERCEPTION, in that order."""
    return tuple(p for p in DEFAULT_PERCEPTION if p in available_trackers())


def split_overrides(
    overrides: Mapping[str, Mapping[str, Any]], families: Sequence[str]
) -> tuple[dict[str, dict[str, Any]], Overrides]:
    """(family options by family, scenario overrides) from ``--set`` sections.

    Raises:
        BenchError: for a section that is neither a scenario section nor a selected family.
    """
    family_options: dict[str, dict[str, Any]] = {}
    scenario: Overrides = {}
    for section, table in overrides.items():
        if section in SETTABLE:
            if section in ("avoidance", "perception") and "method" in table:
                flag = "--methods" if section == "avoidance" else "--perception"
                raise BenchError(f"--set {section}.method: a benchmark chooses it with {flag}")
            scenario[section] = dict(table)
        elif section == ALL_FAMILIES or section in families:
            family_options[section] = dict(table)
        elif section in available_families():
            key = next(iter(table))
            raise BenchError(f"--set {section}.{key}: the family {section!r} is not selected")
        else:
            valid = (*SETTABLE, ALL_FAMILIES, *families)
            raise BenchError(f"--set {unknown_key_error('', section, valid)}")
    return family_options, scenario


def family_options(
    name: str, suite_options: Mapping[str, Mapping[str, Any]], set_options: Mapping[str, Any]
) -> Any:
    """The validated options of family ``name``: the suite's, then ``--set``'s on top.

    Keys under ``family`` apply where the family's options have them.

    Raises:
        BenchError: for an unknown key or a bad value.
    """
    cls = family_entry(name).options
    fields = {f.name for f in dataclasses.fields(cls)}
    table: dict[str, Any] = {}
    for source in (suite_options, set_options):
        table |= {k: v for k, v in source.get(ALL_FAMILIES, {}).items() if k in fields}
        table |= dict(source.get(name, {}))
    try:
        return build(cls, table, name)
    except ConfigError as exc:
        raise BenchError(f"--set {exc}") from exc


def method_overrides(overrides: Overrides, method: str) -> Overrides:
    """``overrides`` with the avoidance keys that ``method``'s options do not have dropped."""
    if "avoidance" not in overrides:
        return overrides
    fields = {f.name for f in dataclasses.fields(planner_entry(method).options)}
    kept = {k: v for k, v in overrides["avoidance"].items() if k in fields}
    out = {k: v for k, v in overrides.items() if k != "avoidance"}
    return out | ({"avoidance": kept} if kept else {})


def _check_all_family_keys(table: Mapping[str, Any], families: Sequence[str]) -> None:
    """Every ``family.KEY`` must be an option of at least one selected family."""
    fields = {f.name for name in families for f in dataclasses.fields(family_entry(name).options)}
    for key in table:
        if key not in fields:
            raise BenchError(f"--set {unknown_key_error(ALL_FAMILIES, key, fields)}")


def _check_avoidance_keys(overrides: Overrides, methods: Sequence[str]) -> None:
    keys = overrides.get("avoidance", {})
    fields = {f.name for m in methods for f in dataclasses.fields(planner_entry(m).options)}
    for key in keys:
        if key not in fields:
            err = unknown_key_error("avoidance", key, fields) if fields else None
            what = str(err) if err else f"avoidance.{key}: none of the methods has options"
            raise BenchError(f"--set {what} (of the methods {', '.join(methods)})")


def resolve(
    suite: str = "standard",
    families: Sequence[str] | None = None,
    methods: Sequence[str] | None = None,
    perceptions: Sequence[str] | None = None,
    runs: int | None = None,
    seed: int = 0,
    overrides: Mapping[str, Mapping[str, Any]] | None = None,
) -> BenchConfig:
    """Resolve and validate a benchmark command.

    Raises:
        BenchError: naming the first bad flag or override.
    """
    if suite not in SUITES:
        _names([suite], tuple(SUITES), "suite")
    spec = SUITES[suite]
    names = _names(families, available_families(), "families") if families else spec.family_names()
    method_names = _names(methods, available_planners(), "methods")
    perception_names = _names(perceptions, available_trackers(), "perception")
    if not perceptions:
        perception_names = default_perceptions() or (available_trackers()[0],)
    n_runs = spec.runs if runs is None else runs
    if n_runs < 1:
        raise BenchError(f"--runs: must be >= 1 (got {n_runs})")
    if seed < 0:
        raise BenchError(f"--seed: must be >= 0 (got {seed})")
    set_family, scenario = split_overrides(overrides or {}, names)
    _check_all_family_keys(set_family.get(ALL_FAMILIES, {}), names)
    _check_avoidance_keys(scenario, method_names)
    setups = []
    for name in names:
        options = family_options(name, spec.options, set_family)
        text = canonical_json({"family": dataclasses.asdict(options), "set": scenario})
        setups.append(FamilySetup(name, options, text))
    config = BenchConfig(tuple(setups), method_names, perception_names, n_runs, seed, scenario)
    check_config(config)
    return config


def check_config(config: BenchConfig) -> None:
    """Draw each family's first episode and apply every method, tracker and override to it.

    Raises:
        BenchError: for options no episode fits, or an override the scenario rejects.
    """
    for setup in config.families:
        try:
            episode = make_family(setup.name, setup.options).episode(config.seed, 0)
            for method in config.methods:
                for perception in config.perceptions:
                    scenario = with_methods(episode.scenario, method, perception)
                    apply_overrides(scenario, method_overrides(config.overrides, method))
        except ConfigError as exc:
            raise BenchError(str(exc)) from exc
        except ValueError as exc:
            raise BenchError(f"{setup.name}: {exc}") from exc
