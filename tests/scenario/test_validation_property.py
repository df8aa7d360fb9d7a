"""Property of the loader: any document built from the schema's keys, with any values, gives a
valid scenario or the project's config error, and a valid one simulates a second finitely."""

from __future__ import annotations

import dataclasses
import math
import typing

import numpy as np
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from mecanav.bounds import BOUNDS_KEY
from mecanav.control.backstepping import BacksteppingGains
from mecanav.control.reallocation import ReallocationOptions
from mecanav.model.params import RobotParams
from mecanav.perception import PerceptionConfig
from mecanav.planning.avoidance.base import available_planners, planner_entry
from mecanav.planning.path_optimization import PlannerConfig
from mecanav.scenario.build import build_batch
from mecanav.scenario.config import PathConfig, scenario_from_dict
from mecanav.scenario.validate import ConfigError
from mecanav.sensing.sonar import SonarConfig
from mecanav.sim.faults import FAULT_KINDS, FaultSpec
from mecanav.sim.simulator import SimConfig, run
from mecanav.world.obstacles import ObstacleSpec

CHEAP = {
    # in-range values of the sizes that scale work, kept small so that the test stays fast
    "max_cycles": st.integers(1, 3),
    "colony_size": st.integers(2, 6),
    "via_points": st.integers(1, 3),
    "max_tracks": st.integers(1, 4),
    "horizon_samples": st.integers(2, 5),
    "dt_s": st.sampled_from([0.01, 0.02]),
    "control_period_s": st.sampled_from([0.02, 0.04]),
    "duration_s": st.floats(0.5, 3.0),
    "kind": st.sampled_from(FAULT_KINDS),
    "shape": st.sampled_from(["question_mark_1", "polyline", "optimized", "circle"]),
    "method": st.sampled_from(["none", "priority", "kalman", "two_point", "backstepping", "x"]),
}
ANY_SCALAR = st.one_of(
    st.floats(allow_nan=True, allow_infinity=True),
    st.integers(-(2**63), 2**63 - 1),
    st.integers(-3, 10),
    st.booleans(),
    st.text(max_size=4),
)
ANY = st.one_of(
    ANY_SCALAR,
    st.lists(ANY_SCALAR, max_size=3),
    st.lists(st.lists(ANY_SCALAR, max_size=3), max_size=3),
)


def _in_range(f: dataclasses.Field, hint: typing.Any) -> st.SearchStrategy:
    """Values a field would accept (most of the time): within its declared range and type."""
    if f.name in CHEAP:
        return CHEAP[f.name]
    bounds = f.metadata.get(BOUNDS_KEY)
    lo, hi = (-10.0, 10.0) if bounds is None else (max(bounds.lo, -1e4), min(bounds.hi, 1e4))
    number = st.floats(lo, hi, allow_nan=False, allow_infinity=False)
    text = repr(hint)
    if "int" in text and "float" not in text:
        number = st.integers(math.ceil(lo), math.floor(hi))
    if "bool" in text:
        return st.booleans()
    if "str" in text:
        return st.text(max_size=6)
    if "tuple" in text:
        return st.lists(
            st.lists(number, min_size=2, max_size=2), min_size=2, max_size=4
        ) | st.lists(number, min_size=2, max_size=3)
    return number


def _table(cls: type, extra: dict[str, st.SearchStrategy] | None = None) -> st.SearchStrategy:
    """A table of some of ``cls``'s keys, each with an in-range or an arbitrary value."""
    hints = typing.get_type_hints(cls)
    keys = {
        f.name: st.one_of(_in_range(f, hints[f.name]), ANY)
        for f in dataclasses.fields(cls)
        if f.init and not f.name.startswith("_") and f.name != "layout"
    }
    keys |= extra or {}
    return st.fixed_dictionaries({}, optional=keys)


AVOIDANCE = st.sampled_from(available_planners()).flatmap(
    lambda name: _table(planner_entry(name).options, {"method": st.just(name)})
)
SECTIONS = {
    "simulation": _table(
        SimConfig,
        {"initial_pose": st.one_of(ANY, st.lists(st.floats(-5, 5), min_size=3, max_size=3))},
    ),
    "robot": _table(RobotParams),
    "controller": _table(
        BacksteppingGains, {"method": CHEAP["method"], "reallocation": _table(ReallocationOptions)}
    ),
    "path": _table(PathConfig),
    "obstacles": st.lists(_table(ObstacleSpec), max_size=2),
    "sonar": _table(SonarConfig, {"mount_radius_m": ANY}),
    "perception": _table(PerceptionConfig),
    "avoidance": AVOIDANCE,
    "planner": _table(PlannerConfig),
    "faults": st.lists(_table(FaultSpec), max_size=2),
}
DOCUMENTS = st.fixed_dictionaries(
    {"name": st.one_of(st.text(min_size=1, max_size=8), ANY)}, optional=SECTIONS
)


@settings(
    max_examples=60,
    deadline=None,
    derandomize=True,
    database=None,
    suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large],
)
@given(DOCUMENTS)
def test_any_document_is_a_scenario_or_a_config_error(doc: dict) -> None:
    try:
        sc = scenario_from_dict(doc)
    except ConfigError as exc:
        assert "\n" not in str(exc)
        return
    sim = dataclasses.replace(sc.simulation, duration_s=1.0)
    try:
        batch = build_batch([sc])
    except ValueError as exc:  # the ABC plan may be infeasible: a clean error of its own
        assert str(exc).startswith("infeasible plan"), exc
        return
    rec = run(batch, sim)
    assert np.all(np.isfinite(rec.channels["state"]))
