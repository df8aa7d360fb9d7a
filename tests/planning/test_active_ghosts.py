"""priority_active's memory of moving tracks that ended (``move_memory``, item 16)."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from planner_checks import _arrays, _equal, _world, context, random_inputs
from priority_helpers import one_track_input, straight_planner
from test_active_behind import _tracks

from mecanav.planning.avoidance import make_planner
from mecanav.planning.avoidance import move_memory as mm
from mecanav.planning.avoidance.active_options import ActiveOptions
from mecanav.planning.avoidance.checks import check_problem
from mecanav.sensing.base import Readings
from mecanav.sensing.layout import SonarLayout
from mecanav.types import AVOIDING, TRACKING

OPTS = ActiveOptions(ghost_hold_s=3.0, ghost_near_speed_m_s=10.0)
GEOMETRY = (np.deg2rad(7.5), 3.0, 0.15, 0.2)
"""Half the cone angle, the sonars' range, the assumed track radius, the robot's radius."""


def _step(m, tracks, t_s, readings=None, pose=None, o=OPTS):
    pose = np.zeros((tracks.n_worlds, 3)) if pose is None else pose
    return mm.ghost_step(m, tracks, t_s, pose, readings, None, GEOMETRY, o)


def _gone(tracks):
    return dataclasses.replace(tracks, track_id=np.full(tracks.track_id.shape, -1))


def _one_sonar(range_m: float) -> Readings:
    """One sonar at the robot's centre pointing along +x, fired, hearing ``range_m``."""
    layout = SonarLayout(mount_angle_rad=(0.0,), pointing_angle_rad=(0.0,), mount_radius_m=0.0)
    return Readings(np.array([[range_m]]), np.array([[True]]), layout)


def test_a_moving_track_that_ends_near_the_robot_becomes_a_moving_ghost() -> None:
    moving = _tracks([(1.0, 0.5)], [(0.0, -0.2)])
    m = _step(mm.ghost_init(1, 1), moving, 1.0)
    assert m.keep_id[0, 0] == 0 and not (m.until_s > 1.0).any()
    m = _step(m, _gone(moving), 1.1)
    assert m.until_s[0, 0] == pytest.approx(1.1 + OPTS.ghost_hold_s)
    shown = mm.with_ghosts(_gone(moving), m, 2.1, OPTS)
    assert shown.capacity == 2 and shown.valid[0].tolist() == [False, True]
    assert shown.track_id[0, 1] == mm.GHOST_ID
    # the centre goes on at the last velocity from the kept time; the radius grows since
    # the end at ghost_grow_m_s (0.15 m + 1 s · 0.1 m/s)
    np.testing.assert_allclose(shown.position_m[0, 1], [1.0, 0.5 - 0.2 * 1.1])
    np.testing.assert_allclose(shown.velocity_m_s[0, 1], [0.0, -0.2])
    assert shown.radius_m[0, 1] == pytest.approx(0.15 + 0.1)
    assert shown.n_readings[0, 1] >= OPTS.min_track_readings
    # the predictive planner takes it for a moving track crossing the path (numpy reference)
    planner = straight_planner("priority_active", ghost_hold_s=3.0, kernel="numpy").inner
    inp = dataclasses.replace(one_track_input(planner, (1.0, 0.5), 3.0), tracks=shown)
    valid, _, vel, direction = planner._threat_tables(inp, np.array([[1.0, 0.0]]))
    assert valid[0].tolist() == [False, True]
    np.testing.assert_allclose(vel[0, 1], [0.0, -0.2])
    assert direction[0, 1] == -1  # left to right across the +x path
    # the growth stops at ghost_grow_max_m
    capped = dataclasses.replace(OPTS, ghost_grow_max_m=0.2)
    late = mm.with_ghosts(_gone(moving), m, 4.0, capped)
    assert late.radius_m[0, 1] == pytest.approx(0.15 + 0.2)
    # forgotten after ghost_hold_s
    m = _step(m, _gone(moving), 1.1 + OPTS.ghost_hold_s + 0.05)
    assert not (m.until_s > 0.0).any()
    empty = _gone(moving)
    assert mm.with_ghosts(empty, m, 4.2, OPTS) is empty


def test_standing_young_or_far_tracks_leave_no_ghost() -> None:
    cases = {
        "standing": _tracks([(1.0, 0.5)], [(0.05, 0.0)]),
        "young": dataclasses.replace(_tracks([(1.0, 0.5)], [(0.0, -0.3)]), age_s=np.array([[0.3]])),
        "far": _tracks([(4.0, 0.0)], [(0.0, -0.3)]),  # 3.65 m from the rim, 2 m asked
        "unsure": dataclasses.replace(
            _tracks([(1.0, 0.5)], [(0.0, -0.3)]),
            covariance=np.diag([0.0, 0.0, 0.1, 0.1])[None, None].copy(),  # σ_v 0.32 m/s
        ),
    }
    for name, tracks in cases.items():
        m = _step(_step(mm.ghost_init(1, 1), tracks, 1.0), _gone(tracks), 1.1)
        assert not (m.until_s > 1.1).any(), name


def test_another_track_in_the_slot_ends_the_kept_one_and_a_track_near_it_forgets_it() -> None:
    moving = _tracks([(1.0, 0.5)], [(0.0, -0.2)])
    m = _step(mm.ghost_init(1, 1), moving, 1.0)
    other = dataclasses.replace(_tracks([(-1.5, -1.0)], [(0.3, 0.0)]), track_id=np.array([[9]]))
    m = _step(m, other, 1.1)
    assert m.until_s[0, 0] > 1.1  # the slot holds another id: a ghost
    assert m.keep_id[0, 0] == 9  # and the new track is kept in turn
    # a live track within ghost_near_m of the ghost's centre (here track 9, re-estimated
    # there): the disc has a track again
    near = dataclasses.replace(_tracks([(1.1, 0.4)], [(0.3, 0.0)]), track_id=np.array([[9]]))
    again = _step(m, near, 1.2)
    assert not (again.until_s > 1.2).any()
    # a young track there (ghost_min_age_s, ghost_min_readings) may be a stray echo's: kept
    young = dataclasses.replace(near, age_s=np.array([[0.2]]), n_readings=np.array([[2]]))
    assert _step(m, young, 1.2).until_s[0, 0] > 1.2
    # with ghost_near_speed_m_s, one that moves otherwise than the ghost (track 0's, at
    # (0, -0.2) m/s; track 9 here at (0.3, 0) m/s) is another disc's: kept
    by_speed = dataclasses.replace(OPTS, ghost_near_speed_m_s=0.15)
    assert _step(m, near, 1.2, o=by_speed).until_s[0, 0] > 1.2
    alike = dataclasses.replace(near, velocity_m_s=np.array([[[0.05, -0.25]]]))
    assert not (_step(m, alike, 1.2, o=by_speed).until_s > 1.2).any()


def test_a_cone_that_sees_its_place_free_twice_forgets_the_ghost() -> None:
    moving = _tracks([(1.0, 0.0)], [(0.0, 0.2)])
    m = _step(mm.ghost_init(1, 1), moving, 1.0)
    m = _step(m, _gone(moving), 1.0)  # gone at the kept time: the centre is still at (1, 0)
    kept = _step(m, _gone(moving), 1.0, _one_sonar(0.85))  # an echo at its surface
    assert kept.until_s[0, 0] > 1.0 and kept.seen_free[0, 0] == 0
    once = _step(m, _gone(moving), 1.0, _one_sonar(np.nan))
    assert once.until_s[0, 0] > 1.0 and once.seen_free[0, 0] == 1
    twice = _step(once, _gone(moving), 1.0, _one_sonar(np.nan))
    assert not (twice.until_s > 1.0).any()


def _decide(hold_s: float, kernel: str) -> tuple[np.ndarray, int]:
    """The reference velocity and mode 0.8 s after a track on a collision course from the right
    (1 m ahead, 0.75 m aside, coming at 0.3 m/s) was seen for three ticks and then ended."""
    planner = straight_planner(
        "priority_active", ghost_hold_s=hold_s, kernel=kernel, scan_trigger="off"
    )
    inp = one_track_input(planner.inner, (4.0, -0.75), 3.0)
    moving = dataclasses.replace(
        inp.tracks, velocity_m_s=np.array([[[0.0, 0.3]]]), covariance=np.zeros((1, 1, 4, 4)),
        n_readings=np.array([[20]]), last_seen_s=np.array([[inp.t_s]]),
    )  # fmt: skip
    state = planner.init(1)
    for k in range(3):
        t = inp.t_s + 0.02 * k
        seen = dataclasses.replace(
            moving, position_m=moving.position_m + np.array([0.0, 0.006 * k])
        )
        state, out = planner.plan(state, dataclasses.replace(inp, t_s=t, tracks=seen))
    assert int(state.inner.mode[0]) != 0  # the live track makes the robot avoid
    for k in range(3, 43):
        state, out = planner.plan(
            state, dataclasses.replace(inp, t_s=inp.t_s + 0.02 * k, tracks=_gone(moving))
        )
    return out.reference.velocity[0], int(state.inner.mode[0])


@pytest.mark.parametrize("kernel", ["numba", "numpy"])
def test_the_ghost_of_an_ended_track_keeps_the_robot_avoiding(kernel: str) -> None:
    v_off, mode_off = _decide(0.0, kernel)
    v_on, mode_on = _decide(3.0, kernel)
    # without the memory the track's end frees the way: the robot tracks its path again at
    # full speed; with it the disc goes on and the robot keeps avoiding, moving aside to the
    # right, behind the disc's way
    assert mode_off == TRACKING and v_off[0] == pytest.approx(0.28) and v_off[1] == 0.0
    assert mode_on == AVOIDING and v_on[1] < -0.2 and v_on[0] < 0.2


def _ticks(options: dict, inputs: list, n: int) -> list:
    planner = make_planner("priority_active", options, context())
    state, outs = planner.init(n), []
    for inp in inputs:
        state, out = planner.plan(state, inp)
        outs.append((state, out))
    return outs


def test_off_or_never_kept_is_the_planner_without_the_memory_bit_for_bit() -> None:
    problem = check_problem(n_worlds=9, n_ticks=40, seed=4)
    off = _ticks({"ghost_hold_s": 0.0}, problem.inputs, 9)
    never = _ticks({"ghost_hold_s": 3.0, "ghost_min_readings": 100000}, problem.inputs, 9)
    assert all(s.ghost is None for s, _ in off)
    for (_, a), (_, b) in zip(off, never, strict=True):
        assert _equal(_arrays(a), _arrays(b))


def _vanishing_inputs(n: int) -> list:
    """Random inputs whose tracks end in some worlds halfway through."""
    ctx = context()
    inputs = random_inputs(ctx, n, 6, 12, np.random.default_rng(5))
    out = []
    for k, inp in enumerate(inputs):
        ids = inp.tracks.track_id.copy()
        if k >= 6:
            ids[0, :3] = -1
            ids[2, 1:] = -1
        out.append(dataclasses.replace(inp, tracks=dataclasses.replace(inp.tracks, track_id=ids)))
    return out


def test_each_world_keeps_its_ghosts_on_its_own() -> None:
    n = 4
    options = {"ghost_hold_s": 3.0, "ghost_min_readings": 1, "ghost_min_age_s": 0.0,
               "ghost_near_speed_m_s": 0.15, "ghost_standing_m": 0.1}  # fmt: skip
    inputs = _vanishing_inputs(n)
    batch = _ticks(options, inputs, n)
    last = batch[-1][0].ghost
    assert (last.until_s > inputs[-1].t_s).any()  # some ghost exists
    for i in range(n):
        alone = _ticks(options, [_world(inp, i) for inp in inputs], 1)
        for (s1, o1), (sb, ob) in zip(alone, batch, strict=True):
            assert _equal(_arrays(o1), _arrays(_world(ob, i))), f"world {i} depends on N"
            assert _equal(_arrays(s1.ghost), _arrays(_world(sb.ghost, i)))


def test_ghost_options_defaults_and_ranges() -> None:
    o = ActiveOptions()
    assert o.ghost_hold_s == 6.0 and o.ghost_range_m == 2.0 and o.ghost_near_speed_m_s == 0.15
    for field, bad in [("ghost_hold_s", -1.0), ("ghost_grow_m_s", -0.1), ("ghost_near_m", -1)]:
        with pytest.raises(ValueError):
            ActiveOptions(**{field: bad})


def test_a_track_at_a_standing_place_is_not_kept_for_a_ghost() -> None:
    moving = _tracks([(1.0, 0.5)], [(0.0, -0.2)])
    pose, at = np.zeros((1, 3)), np.array([[True]])
    m = mm.ghost_step(mm.ghost_init(1, 1), moving, 1.0, pose, None, None, GEOMETRY, OPTS, at)
    assert m.keep_id[0, 0] == -1
    # kept while away from any standing place, then dropped once at one: no ghost after
    m = _step(mm.ghost_init(1, 1), moving, 1.0)
    m = mm.ghost_step(m, moving, 1.1, pose, None, None, GEOMETRY, OPTS, at)
    assert m.keep_id[0, 0] == -1
    assert not (_step(m, _gone(moving), 1.2).until_s > 1.2).any()
