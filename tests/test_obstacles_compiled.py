"""The compiled obstacle motion against its numpy reference: equal bit for bit."""

from __future__ import annotations

import numpy as np

from mecanav.world.obstacles import (
    ObstacleField,
    ObstacleSpec,
    obstacle_states,
    obstacle_states_at,
)

WORLDS = [
    [
        ObstacleSpec(
            0.1, (0, 0), velocity_m_s=(1, 2), acceleration_m_s2=(0.5, -1), max_speed_m_s=3
        ),
        ObstacleSpec(0.1, (1, 0), velocity_m_s=(-0.3, 0.2)),
        ObstacleSpec(0.1, (1, 0), velocity_m_s=(1, 0), acceleration_m_s2=(-0.7, 0.1)),
    ],
    [
        ObstacleSpec(0.2, waypoints_m=((0, 0), (2, 0), (2, 2), (0, 3), (-1, 1)), speed_m_s=0.4),
        ObstacleSpec(0.3, (1, 1)),
        ObstacleSpec(0.2, waypoints_m=((0, 0), (2, 0)), speed_m_s=0.3, patrol="loop"),
    ],
    [ObstacleSpec(0.2, (1.5, 2.0), waypoints_m=((1, 1), (2, 3)), speed_m_s=0.3)],
    [],
]
"""Every kind of motion, a patrol started mid-way, padding slots and an empty world."""


def test_compiled_states_equal_the_reference_bit_for_bit() -> None:
    field = ObstacleField.from_specs(WORLDS)
    times = np.concatenate(
        [[-3.7, 0.0, 0.02, 17.9, 1e4], np.random.default_rng(1).uniform(0, 60, 200)]
    )
    for t in times:
        pos, vel = obstacle_states(field, float(t))
        cpos, cvel = obstacle_states(field, float(t), compiled=True)
        np.testing.assert_array_equal(cpos, pos)  # NaN in padding slots on both
        np.testing.assert_array_equal(cvel, vel)
        assert np.isnan(cpos[3]).all() and np.isfinite(cpos[0]).all()


def test_compiled_states_of_a_world_do_not_depend_on_the_batch() -> None:
    field = ObstacleField.from_specs(WORLDS)
    pos, vel = obstacle_states(field, 7.3, compiled=True)
    for i, world in enumerate(WORLDS[:3]):
        p1, v1 = obstacle_states(ObstacleField.from_specs([world]), 7.3, compiled=True)
        np.testing.assert_array_equal(pos[i, : len(world)], p1[0])
        np.testing.assert_array_equal(vel[i, : len(world)], v1[0])


def test_states_at_many_times_equal_the_calls_one_time_each() -> None:
    field = ObstacleField.from_specs(WORLDS)
    times = [k * 0.02 for k in range(300)] + [-3.7, 1e4]
    for compiled in (True, False):
        pos, vel = obstacle_states_at(field, times, compiled)
        assert pos.shape == (len(times), 4, 3, 2) == vel.shape
        for m, t in enumerate(times):
            p1, v1 = obstacle_states(field, t, compiled)
            assert pos[m].tobytes() == p1.tobytes() and vel[m].tobytes() == v1.tobytes()
