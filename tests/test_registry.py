"""The shared registry: duplicates refused, unknown names listed, every kind listed by `methods`."""

from __future__ import annotations

from dataclasses import dataclass, field

import pytest

from cli_helpers import mecanav as run_cli
from mecanav.methods import all_methods, field_docs, load_plugins, options_of, unit_of
from mecanav.registry import REGISTRIES, Registry

load_plugins()


@dataclass(frozen=True)
class _Opts:
    """Options of a toy method."""

    gap_m: float = 0.2
    """Gap to keep [m]."""
    rate_1_s: float = field(default=2.0, metadata={"range": (0.0, 10.0)})
    """Rate [1/s]."""
    label: str = "x"


def test_duplicate_name_is_refused() -> None:
    reg: Registry = Registry("toy kind for duplicates")
    try:
        reg.register("a", _Opts)(lambda o: o)
        with pytest.raises(ValueError, match="registered already"):
            reg.register("a", _Opts)(lambda o: o)
        assert reg.names() == ("a",)
    finally:
        del REGISTRIES["toy kind for duplicates"]


def test_duplicate_kind_is_refused() -> None:
    with pytest.raises(ValueError, match="exists already"):
        Registry("controller")


def test_unknown_name_lists_the_registered_ones() -> None:
    with pytest.raises(ValueError, match="available: backstepping"):
        REGISTRIES["controller"].entry("nope")


def test_options_carry_default_unit_range_and_doc() -> None:
    info = {o.name: o for o in options_of(_Opts)}
    assert info["gap_m"].default == 0.2 and info["gap_m"].unit == "m"
    assert info["gap_m"].doc == "Gap to keep [m]."
    assert info["rate_1_s"].unit == "1/s" and info["rate_1_s"].range == (0.0, 10.0)
    assert info["label"].unit == "" and info["label"].doc == ""
    assert field_docs(_Opts)["rate_1_s"] == "Rate [1/s]."
    assert unit_of("speed_m_s") == "m/s" and unit_of("x", {"unit": "N"}) == "N"


def test_every_registry_is_listed() -> None:
    listed = {(m.kind, m.name) for m in all_methods()}
    for kind, registry in REGISTRIES.items():
        for name in registry.names():
            assert (kind, name) in listed
    assert ("controller", "backstepping") in listed
    assert ("avoidance method", "priority_predictive") in listed


def test_methods_command_prints_every_method() -> None:
    result = run_cli("methods")
    assert result.returncode == 0, result.stderr
    for kind, registry in REGISTRIES.items():
        for name in registry.names():
            if registry.entry(name).factory.__module__.startswith("mecanav."):  # built in
                assert f"{kind} '{name}'" in result.stdout
    assert "trigger_distance_m" in result.stdout


def test_methods_command_rejects_an_unknown_kind() -> None:
    result = run_cli("methods", "nonsense")
    assert result.returncode == 2
    assert result.stderr.count("\n") == 1 and "unknown kind" in result.stderr
