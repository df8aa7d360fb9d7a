"""Tests of closed-form obstacle motion, padding and clearances."""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from mecanav.world.obstacles import (
    KIND_ACCELERATING,
    KIND_CONSTANT_VELOCITY,
    KIND_PATROL,
    KIND_STATIC,
    ObstacleField,
    ObstacleSpec,
    cap_time_s,
    centre_distances,
    clearance,
    obstacle_states,
)


def _state(spec: ObstacleSpec, t: float) -> tuple[np.ndarray, np.ndarray]:
    pos, vel = obstacle_states(ObstacleField.from_specs([[spec]]), t)
    return pos[0, 0], vel[0, 0]


def _track(spec: ObstacleSpec, times: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    field = ObstacleField.from_specs([[spec]])
    states = [obstacle_states(field, float(t)) for t in times]
    return np.array([p[0, 0] for p, _ in states]), np.array([v[0, 0] for _, v in states])


def test_kinds() -> None:
    assert ObstacleSpec(0.1, (0, 0)).kind == KIND_STATIC
    assert ObstacleSpec(0.1, (0, 0), velocity_m_s=(1, 0)).kind == KIND_CONSTANT_VELOCITY
    patrol = ObstacleSpec(0.1, waypoints_m=((0, 0), (1, 0)), speed_m_s=1)
    assert patrol.kind == KIND_PATROL
    assert ObstacleSpec(0.1, (0, 0), acceleration_m_s2=(1, 0)).kind == KIND_ACCELERATING


def test_static() -> None:
    for t in (0.0, 3.0, 1e6):
        pos, vel = _state(ObstacleSpec(0.15, (1.5, -2.0)), t)
        np.testing.assert_array_equal(pos, [1.5, -2.0])
        np.testing.assert_array_equal(vel, [0.0, 0.0])


def test_constant_velocity_exact_at_any_time() -> None:
    spec = ObstacleSpec(0.15, (1.0, 2.0), velocity_m_s=(0.3, -0.2))
    for t in (0.0, 0.7, 1234.5):
        pos, vel = _state(spec, t)
        np.testing.assert_allclose(pos, [1.0 + 0.3 * t, 2.0 - 0.2 * t], rtol=1e-14, atol=1e-14)
        np.testing.assert_array_equal(vel, [0.3, -0.2])


def test_ping_pong_reverses_at_the_ends() -> None:
    spec = ObstacleSpec(0.15, waypoints_m=((0, 0), (1, 0), (1, 1)), speed_m_s=1.0)
    expected = {
        0.5: ([0.5, 0], [1, 0]),
        1.5: ([1, 0.5], [0, 1]),
        2.5: ([1, 0.5], [0, -1]),
        3.5: ([0.5, 0], [-1, 0]),
        4.5: ([0.5, 0], [1, 0]),
        4.0 + 1.5 + 400.0: ([1, 0.5], [0, 1]),
    }
    for t, (p, v) in expected.items():
        pos, vel = _state(spec, t)
        np.testing.assert_allclose(pos, p, atol=1e-12)
        np.testing.assert_allclose(vel, v, atol=1e-12)
    np.testing.assert_allclose(_state(spec, 2.0)[0], [1, 1], atol=1e-12)


def test_ping_pong_crosses_a_line_twice_per_period() -> None:
    spec = ObstacleSpec(0.15, waypoints_m=((0, -1), (0, 1)), speed_m_s=0.5)  # period 8 s
    times = np.linspace(0.05, 7.95, 400)
    pos, vel = _track(spec, times)
    crossings = np.flatnonzero(np.diff(np.sign(pos[:, 1] - 0.3)) != 0)
    assert len(crossings) == 2
    assert vel[crossings[0], 1] > 0 > vel[crossings[1], 1]
    assert np.all(pos[:, 1] <= 1.0) and np.all(pos[:, 1] >= -1.0)


def test_loop_closes_to_first_waypoint() -> None:
    square = ((0, 0), (1, 0), (1, 1), (0, 1))
    spec = ObstacleSpec(0.15, waypoints_m=square, speed_m_s=1.0, patrol="loop")
    pos, vel = _state(spec, 3.5)
    np.testing.assert_allclose(pos, [0, 0.5], atol=1e-12)
    np.testing.assert_allclose(vel, [0, -1], atol=1e-12)
    times = np.linspace(0, 4, 33)
    p1, v1 = _track(spec, times)
    p2, _ = _track(spec, times + 40.0)
    np.testing.assert_allclose(p1, p2, atol=1e-12)
    np.testing.assert_allclose(np.linalg.norm(v1, axis=1), 1.0)


def test_patrol_start_position_on_path() -> None:
    spec = ObstacleSpec(0.15, (1, 0.25), waypoints_m=((0, 0), (1, 0), (1, 1)), speed_m_s=1.0)
    np.testing.assert_allclose(_state(spec, 0.0)[0], [1, 0.25], atol=1e-12)
    for t, p, v in ((0.5, [1, 0.75], [0, 1]), (1.0, [1, 0.75], [0, -1]), (2.0, [0.75, 0], [-1, 0])):
        pos, vel = _state(spec, t)
        np.testing.assert_allclose(pos, p, atol=1e-12)
        np.testing.assert_allclose(vel, v, atol=1e-12)


def test_acceleration_with_speed_cap() -> None:
    spec = ObstacleSpec(0.2, (0, 0), velocity_m_s=(1, 0), acceleration_m_s2=(0, 1), max_speed_m_s=2)
    t_cap = math.sqrt(3.0)  # |(1, t)| = 2
    pos, vel = _state(spec, 1.0)
    np.testing.assert_allclose(pos, [1.0, 0.5])
    np.testing.assert_allclose(vel, [1.0, 1.0])
    pos, vel = _state(spec, t_cap + 2.0)
    np.testing.assert_allclose(vel, [1.0, t_cap])
    np.testing.assert_allclose(pos, [t_cap + 2.0, 0.5 * t_cap**2 + 2.0 * t_cap])
    times = np.linspace(0, 5, 501)
    _, v = _track(spec, times)
    speed = np.linalg.norm(v, axis=1)
    assert speed.max() <= 2.0 + 1e-12
    np.testing.assert_allclose(speed[times > t_cap], 2.0)


def test_deceleration_through_zero_then_cap() -> None:
    assert cap_time_s((2.0, 0.0), (-1.0, 0.0), 2.0) == pytest.approx(4.0)
    assert cap_time_s((1.0, 0.0), (0.0, 0.0), 2.0) == math.inf
    assert cap_time_s((1.0, 0.0), (1.0, 0.0), None) == math.inf
    spec = ObstacleSpec(
        0.2, (0, 0), velocity_m_s=(2, 0), acceleration_m_s2=(-1, 0), max_speed_m_s=2
    )
    pos, vel = _state(spec, 10.0)
    np.testing.assert_allclose(vel, [-2.0, 0.0])
    np.testing.assert_allclose(pos, [2 * 4 - 0.5 * 16 - 2.0 * 6, 0.0])


@settings(max_examples=60, deadline=None)
@given(
    v0=st.tuples(st.floats(-2, 2), st.floats(-2, 2)),
    acc=st.tuples(st.floats(-3, 3), st.floats(-3, 3)),
    extra=st.floats(0.0, 2.0),
    t=st.floats(0.0, 20.0),
)
def test_accelerating_position_is_integral_of_velocity(
    v0: tuple[float, float], acc: tuple[float, float], extra: float, t: float
) -> None:
    vmax = math.hypot(*v0) + extra + 1e-3
    spec = ObstacleSpec(0.1, (0, 0), velocity_m_s=v0, acceleration_m_s2=acc, max_speed_m_s=vmax)
    field = ObstacleField.from_specs([[spec]])
    h = 1e-4
    (p_lo, _), (_, v), (p_hi, _) = (obstacle_states(field, t + s) for s in (-h, 0.0, h))
    assert np.linalg.norm(v) <= vmax * (1 + 1e-9)
    np.testing.assert_allclose((p_hi - p_lo) / (2 * h), v, atol=1e-3 * (1 + abs(np.max(acc))))


@settings(max_examples=60, deadline=None)
@given(
    pts=st.lists(st.tuples(st.integers(-5, 5), st.integers(-5, 5)), min_size=2, max_size=5),
    loop=st.booleans(),
    t=st.floats(0.0, 100.0),
)
def test_patrol_stays_on_path_at_constant_speed(
    pts: list[tuple[int, int]], loop: bool, t: float
) -> None:
    closed = [*pts, pts[0]] if loop else pts
    if any(a == b for a, b in itertools.pairwise(closed)):
        return
    spec = ObstacleSpec(
        0.1, waypoints_m=tuple(pts), speed_m_s=0.7, patrol="loop" if loop else "ping_pong"
    )
    pos, vel = _state(spec, t)
    np.testing.assert_allclose(np.linalg.norm(vel), 0.7)
    a, b = np.array(closed[:-1], float), np.array(closed[1:], float)
    frac = np.clip(np.einsum("ij,ij->i", pos - a, b - a) / np.sum((b - a) ** 2, axis=1), 0, 1)
    assert np.min(np.linalg.norm(a + frac[:, None] * (b - a) - pos, axis=1)) < 1e-9


def test_padding_inactive_slots() -> None:
    worlds = [
        [ObstacleSpec(0.15, (1, 0)), ObstacleSpec(0.15, (3, 0), velocity_m_s=(0, 1))],
        [],
        [ObstacleSpec(0.2, waypoints_m=((0, 0), (1, 0), (1, 1)), speed_m_s=1, patrol="loop")],
    ]
    field = ObstacleField.from_specs(worlds)
    assert (field.n_worlds, field.n_slots) == (3, 2)
    np.testing.assert_array_equal(field.active, [[True, True], [False, False], [True, False]])
    pos, vel = obstacle_states(field, 1.0)
    assert pos.shape == vel.shape == (3, 2, 2)
    assert np.all(np.isnan(pos[~field.active])) and np.all(np.isnan(vel[~field.active]))
    assert np.all(np.isfinite(pos[field.active]))
    with pytest.raises(ValueError):
        field.radius_m[0, 0] = 1.0


def test_clearance_and_centre_distances() -> None:
    field = ObstacleField.from_specs(
        [
            [ObstacleSpec(0.15, (1, 0)), ObstacleSpec(0.15, (0, 3))],
            [],
            [ObstacleSpec(0.5, (0, 0.5))],
        ]
    )
    pos, _ = obstacle_states(field, 0.0)
    robot = np.zeros((3, 2))
    d = centre_distances(robot, field, pos)
    np.testing.assert_allclose(d[0], [1.0, 3.0])
    assert np.all(np.isinf(d[1])) and np.isinf(d[2, 1])
    np.testing.assert_allclose(clearance(robot, 0.25, field, pos), [0.6, np.inf, -0.25])


def test_empty_field() -> None:
    field = ObstacleField.from_specs([[], []])
    pos, _ = obstacle_states(field, 2.0)
    assert pos.shape == (2, 0, 2)
    np.testing.assert_array_equal(clearance(np.zeros((2, 2)), 0.25, field, pos), [np.inf] * 2)


def test_batch_independence() -> None:
    worlds = [
        [
            ObstacleSpec(
                0.1, (0, 0), velocity_m_s=(1, 2), acceleration_m_s2=(0.5, -1), max_speed_m_s=3
            )
        ],
        [
            ObstacleSpec(0.2, waypoints_m=((0, 0), (2, 0), (2, 2), (0, 3), (-1, 1)), speed_m_s=0.4),
            ObstacleSpec(0.3, (1, 1)),
            ObstacleSpec(0.2, waypoints_m=((0, 0), (2, 0)), speed_m_s=0.3, patrol="loop"),
        ],
        [ObstacleSpec(0.2, waypoints_m=((1, 1), (2, 3)), speed_m_s=0.3)],
    ]
    batch = ObstacleField.from_specs(worlds)
    for t in (0.0, 1.3, 17.9):
        pos, vel = obstacle_states(batch, t)
        for i, world in enumerate(worlds):
            p1, v1 = obstacle_states(ObstacleField.from_specs([world]), t)
            np.testing.assert_array_equal(pos[i, : len(world)], p1[0])
            np.testing.assert_array_equal(vel[i, : len(world)], v1[0])


WAYPOINTS = ((0.0, 0.0), (1.0, 0.0))


@pytest.mark.parametrize(
    ("kwargs", "name"),
    [
        ({"radius_m": 0.0, "position_m": (0, 0)}, "radius_m"),
        ({"radius_m": -1.0, "position_m": (0, 0)}, "radius_m"),
        ({"radius_m": 0.1}, "position_m"),
        ({"radius_m": 0.1, "position_m": (0, math.nan)}, "position_m"),
        ({"radius_m": 0.1, "waypoints_m": WAYPOINTS}, "speed_m_s"),
        ({"radius_m": 0.1, "waypoints_m": WAYPOINTS, "speed_m_s": 0.0}, "speed_m_s"),
        ({"radius_m": 0.1, "waypoints_m": WAYPOINTS, "speed_m_s": -1.0}, "speed_m_s"),
        ({"radius_m": 0.1, "waypoints_m": ((0, 0),), "speed_m_s": 1.0}, "waypoints_m"),
        ({"radius_m": 0.1, "waypoints_m": ((0, 0), (0, 0)), "speed_m_s": 1.0}, "waypoints_m"),
        (
            {
                "radius_m": 0.1,
                "waypoints_m": ((0, 0), (1, 0), (0, 0)),
                "speed_m_s": 1.0,
                "patrol": "loop",
            },
            "waypoints_m",
        ),
        (
            {"radius_m": 0.1, "waypoints_m": WAYPOINTS, "speed_m_s": 1.0, "patrol": "circle"},
            "patrol",
        ),
        (
            {
                "radius_m": 0.1,
                "waypoints_m": WAYPOINTS,
                "speed_m_s": 1.0,
                "acceleration_m_s2": (1, 0),
            },
            "acceleration_m_s2",
        ),
        (
            {"radius_m": 0.1, "waypoints_m": WAYPOINTS, "speed_m_s": 1.0, "velocity_m_s": (1, 0)},
            "velocity_m_s",
        ),
        (
            {"radius_m": 0.1, "position_m": (0, 1), "waypoints_m": WAYPOINTS, "speed_m_s": 1.0},
            "position_m",
        ),
        ({"radius_m": 0.1, "position_m": (0, 0), "speed_m_s": 1.0}, "speed_m_s"),
        ({"radius_m": 0.1, "position_m": (0, 0), "max_speed_m_s": 1.0}, "max_speed_m_s"),
        (
            {
                "radius_m": 0.1,
                "position_m": (0, 0),
                "acceleration_m_s2": (1, 0),
                "max_speed_m_s": 0.0,
            },
            "max_speed_m_s",
        ),
        (
            {
                "radius_m": 0.1,
                "position_m": (0, 0),
                "velocity_m_s": (3, 0),
                "acceleration_m_s2": (1, 0),
                "max_speed_m_s": 2.0,
            },
            "max_speed_m_s",
        ),
        ({"radius_m": 0.1, "position_m": (0, 0), "velocity_m_s": (1, 2, 3)}, "velocity_m_s"),
    ],
)
def test_bad_specs_raise_with_field_name(kwargs: dict, name: str) -> None:
    with pytest.raises(ValueError, match=f"^{name}:"):
        ObstacleSpec(**kwargs)


def test_spec_normalizes_pairs_to_float_tuples() -> None:
    spec = ObstacleSpec(0.1, waypoints_m=[[0, 0], np.array([1, 2])], speed_m_s=1.0)  # type: ignore[arg-type]
    assert spec.waypoints_m == ((0.0, 0.0), (1.0, 2.0))
    assert hash(spec) == hash(ObstacleSpec(0.1, waypoints_m=((0, 0), (1, 2)), speed_m_s=1.0))
