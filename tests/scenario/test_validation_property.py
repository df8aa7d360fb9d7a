"""Property of the loader: any document built from the schema's keys, with any values, gives a
valid scenario or the project's config error, and a valid one simulates a second finitely."""

from __future__ import annotations

import dataclasses
import math
import types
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
}
CHOICES = {
    "kind": FAULT_KINDS,
    "shape": ("question_mark_1", "question_mark_2", "polyline", "optimized", "circle"),
    "heading": ("tangent", "fixed"),
    "patrol": ("ping_pong", "loop"),
    "firing": ("simultaneous", "groups"),
    "pose_source": ("true", "odometry"),
    "measurement_model": ("cone", "centre"),
    "method": ("kalman", "two_point", "backstepping", "none"),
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


def _mostly(valid: st.SearchStrategy) -> st.SearchStrategy:
    """``valid`` nine times in ten, any value the tenth."""
    return st.integers(0, 9).flatmap(lambda i: ANY if i == 9 else valid)


def _unwrap(hint: typing.Any) -> typing.Any:
    """The non-None member of an optional type."""
    if typing.get_origin(hint) in (typing.Union, types.UnionType):
        return next(a for a in typing.get_args(hint) if a is not type(None))
    return hint


def _shaped(hint: typing.Any, number: st.SearchStrategy) -> st.SearchStrategy:
    """Numbers, or lists of numbers shaped like the tuple type ``hint``."""
    if typing.get_origin(hint) is not tuple:
        return number
    args = typing.get_args(hint)
    if len(args) == 2 and args[1] is Ellipsis:
        return st.lists(_shaped(args[0], number), min_size=2, max_size=4)
    return st.tuples(*[_shaped(a, number) for a in args]).map(list)


def _in_range(f: dataclasses.Field, hint: typing.Any) -> st.SearchStrategy:
    """Values a field would accept (most of the time): within its declared range and type."""
    if f.name in CHEAP:
        return CHEAP[f.name]
    if f.name in CHOICES:
        return st.sampled_from(CHOICES[f.name])
    hint = _unwrap(hint)
    if hint is bool:
        return st.booleans()
    if hint is str:
        return st.just(f.default) if isinstance(f.default, str) else st.text(max_size=6)
    b = f.metadata.get(BOUNDS_KEY)
    lo, hi = (-10.0, 10.0) if b is None else (max(b.lo, -1e4), min(b.hi, 1e4))
    number = st.floats(
        lo,
        hi,
        exclude_min=b is not None and b.lo_open and lo == b.lo,
        exclude_max=b is not None and b.hi_open and hi == b.hi,
    )
    leaf = hint
    while typing.get_origin(leaf) is tuple:
        leaf = typing.get_args(leaf)[0]
    if leaf is int:
        number = st.integers(math.ceil(lo) + (b is not None and b.lo_open), math.floor(hi))
    return _shaped(hint, number)


def _table(cls: type, extra: dict[str, st.SearchStrategy] | None = None) -> st.SearchStrategy:
    """A table of some of ``cls``'s keys, nine values in ten in range, the others anything."""
    hints = typing.get_type_hints(cls)
    keys = {
        f.name: _mostly(_in_range(f, hints[f.name]))
        for f in dataclasses.fields(cls)
        if f.init and not f.name.startswith("_") and f.name != "layout"
    }
    return st.fixed_dictionaries({}, optional=keys | (extra or {}))


AVOIDANCE = st.sampled_from(available_planners()).flatmap(
    lambda name: _table(planner_entry(name).options, {"method": st.just(name)})
)
POSE = _mostly(st.lists(st.floats(-5, 5), min_size=3, max_size=3))
SECTIONS = {
    "simulation": _table(SimConfig, {"initial_pose": POSE}),
    "robot": _table(RobotParams),
    "controller": _table(
        BacksteppingGains,
        {"method": _mostly(st.just("backstepping")), "reallocation": _table(ReallocationOptions)},
    ),
    "path": _table(PathConfig),
    "obstacles": st.lists(_table(ObstacleSpec), max_size=2),
    "sonar": _table(SonarConfig, {"mount_radius_m": _mostly(st.floats(0, 1))}),
    "perception": _table(PerceptionConfig),
    "avoidance": AVOIDANCE,
    "planner": _table(PlannerConfig),
    "faults": st.lists(_table(FaultSpec), max_size=2),
}
NAMES = _mostly(st.from_regex(r"[a-z][a-z0-9_]{0,7}", fullmatch=True))
DOCUMENTS = st.fixed_dictionaries({"name": NAMES}, optional=SECTIONS)


@settings(
    max_examples=30,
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
