"""The shared velocity-command layer: progress, carrot, modes and the reference it builds."""

from __future__ import annotations

import dataclasses

import numpy as np
from planner_checks import check_doc_page

from mecanav.planning.avoidance.command import (
    CommandOptions,
    advance,
    cap_speed,
    init_state,
    path_targets,
)
from mecanav.planning.avoidance.neighbours import ObstacleOptions
from mecanav.planning.reference import TimedPolyline
from mecanav.types import AVOIDING, RETURNING, STOPPED, TRACKING

REF = TimedPolyline(np.array([[0.0, 0.0], [8.0, 0.0]]), speed_m_s=0.28)
OPTIONS = CommandOptions()
DT = 0.02


def test_preferred_velocity_is_the_paths_on_it_and_pulls_back_off_it() -> None:
    state = init_state(REF, 2)
    state = dataclasses.replace(
        state,
        progress_s=np.array([5.0, 5.0]),
        mode=np.array([TRACKING, RETURNING], dtype=np.int8),
        point_m=np.array([[0.0, 0.0], [REF.sample(5.0).pose[0, 0], 0.2]]),
    )
    tg = path_targets(REF, state, OPTIONS)
    np.testing.assert_array_equal(tg.preferred_m_s[0], tg.base.velocity[0, :2])
    # 0.2 m left of the path: toward the carrot 1 m further on, at the nominal speed
    to_carrot = tg.carrot_m[1] - [tg.base.pose[1, 0], 0.2]
    np.testing.assert_allclose(tg.preferred_m_s[1], 0.28 * to_carrot / np.hypot(*to_carrot))
    np.testing.assert_allclose(tg.carrot_m[1], tg.base.pose[1, :2] + [OPTIONS.lookahead_m, 0.0])


def test_cap_speed_keeps_direction() -> None:
    v = cap_speed(np.array([[3.0, 4.0], [0.1, 0.0]]), 1.0)
    np.testing.assert_allclose(v, [[0.6, 0.8], [0.1, 0.0]])


def run_commands(commands: list[tuple[np.ndarray, bool]], start_s: float = 3.0):
    """Drive the layer with (velocity, engaged) commands, the robot exactly on its reference."""
    state = dataclasses.replace(init_state(REF, 1), progress_s=np.array([start_s]))
    robot = REF.sample(start_s).pose.copy()
    modes, refs = [], []
    for v, engaged in commands:
        tg = path_targets(REF, state, OPTIONS)
        command = tg.preferred_m_s if v is None else np.atleast_2d(v)
        state, out = advance(REF, state, tg, command, np.array([engaged]), robot, OPTIONS, DT)
        robot = out.reference.pose.copy()
        modes.append(int(out.mode[0]))
        refs.append(out.reference)
    return modes, refs, state


def test_modes_follow_the_commands_and_the_path_is_regained() -> None:
    sideways = np.array([0.28, 0.2])
    commands = [(sideways, True)] * 50 + [(np.zeros(2), True)] * 30 + [(None, False)] * 900
    modes, refs, state = run_commands(commands)
    assert modes[0] == AVOIDING and modes[79] == STOPPED
    assert modes[80] == RETURNING and modes[-1] == TRACKING
    back = modes.index(TRACKING, 80)
    # tracking again: the reference is the path's at the progress, the point within tolerance
    last = refs[-1]
    base = REF.sample(state.progress_s - DT)
    np.testing.assert_array_equal(last.pose, base.pose)
    assert back < 900
    # the reference velocity changes by at most accel · dt a tick while not tracking
    vel = np.array([r.velocity[0, :2] for r in refs[: back - 1]])
    steps = np.hypot(*np.diff(vel, axis=0).T)
    assert steps.max() <= OPTIONS.accel_m_s2 * DT + 1e-12
    # the progress advanced along the path while the reference moved sideways and back
    assert state.progress_s[0] > 3.0 + 0.5


def test_reference_point_stays_on_a_leash_to_the_robot() -> None:
    state = dataclasses.replace(init_state(REF, 1), progress_s=np.array([3.0]))
    robot = REF.sample(3.0).pose.copy()  # the robot stands still
    for _ in range(100):
        tg = path_targets(REF, state, OPTIONS)
        state, _ = advance(
            REF, state, tg, np.array([[0.4, 0.0]]), np.array([True]), robot, OPTIONS, DT
        )
    gap = np.hypot(*(state.point_m[0] - robot[0, :2]))
    assert gap <= OPTIONS.max_lag_m + 1e-12


def test_doc_page_lists_every_shared_option_with_its_default() -> None:
    check_doc_page("velocity_command.md", CommandOptions)
    check_doc_page("velocity_command.md", ObstacleOptions)


def _tracks_with_radius(radius_m: float) -> object:
    """One world, one standing track 2 m ahead that the tracker sizes at ``radius_m``."""
    from mecanav.perception.tracks import track_table

    one = np.ones((1, 1))
    return track_table(
        0.0,
        track_id=np.zeros((1, 1), dtype=np.int64),
        position_m=np.array([[[2.0, 0.0]]]),
        velocity_m_s=np.zeros((1, 1, 2)),
        covariance=np.zeros((1, 1, 4, 4)),
        birth_s=0.0 * one,
        n_readings=np.full((1, 1), 5, dtype=np.int64),
        last_seen_s=0.0 * one,
        direction=np.zeros((1, 1), dtype=np.int64),
        radius_m=np.array([[radius_m]]),
    )


def test_a_tracks_disc_is_its_reported_radius_unless_assumed() -> None:
    from mecanav.model.params import RobotParams
    from mecanav.planning.avoidance.base import PlannerContext, PlannerInput
    from mecanav.planning.avoidance.neighbours import neighbours

    ctx = PlannerContext(REF, RobotParams(), None, DT, obstacle_radius_m=0.15)
    inp = PlannerInput(
        t_s=0.0,
        pose=np.zeros((1, 3)),
        velocity=np.zeros((1, 3)),
        base=None,
        base_dir=None,
        tracks=_tracks_with_radius(0.4),
        ranges=None,
    )
    got = neighbours(inp, ctx, ObstacleOptions())
    assert got.valid[0, 0] and got.radius_m[0, 0] == 0.4
    assumed = neighbours(inp, ctx, ObstacleOptions(track_radius="assumed"))
    assert assumed.radius_m[0, 0] == 0.15
    unsized = dataclasses.replace(inp, tracks=_tracks_with_radius(np.nan))
    assert neighbours(unsized, ctx, ObstacleOptions()).radius_m[0, 0] == 0.15


def test_track_radius_names_its_choices() -> None:
    import pytest

    from mecanav.planning.avoidance.vo import VoOptions

    with pytest.raises(ValueError, match="track_radius: must be one of reported, assumed"):
        VoOptions(track_radius="true")
