"""priority_active's item 18: the stall recovery's side by where the moving tracks will be
(``stall_side_predict_s``, :func:`detour.predicted_side`)."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest
from priority_helpers import straight_planner

from mecanav.perception.base import Tracks
from mecanav.planning.avoidance import detour
from mecanav.planning.avoidance.active_options import ActiveOptions
from mecanav.planning.avoidance.base import PlannerInput
from mecanav.types import TRACKING

SPEED = 0.28
ROBOT_X = 3.0


def _tracks(rows: list[list[tuple[float, float, float, float]]]) -> Tracks:
    """Mature tracks (x, y, vx, vy) per world, padded with empty slots to one width."""
    n, k = len(rows), max(1, max(len(r) for r in rows))
    pos = np.full((n, k, 2), np.nan)
    vel = np.full((n, k, 2), np.nan)
    ids = np.full((n, k), -1)
    for i, row in enumerate(rows):
        for j, (x, y, vx, vy) in enumerate(row):
            pos[i, j], vel[i, j], ids[i, j] = (x, y), (vx, vy), j
    return Tracks(
        track_id=ids, position_m=pos, velocity_m_s=vel,
        covariance=np.zeros((n, k, 4, 4)), age_s=np.full((n, k), 2.0),
        n_readings=np.full((n, k), 10), last_seen_s=np.zeros((n, k)),
        direction=np.zeros((n, k), dtype=np.int8),
    )  # fmt: skip


def _sides(
    tracks: Tracks,
    offset: list[float],
    predict_s: float = 4.0,
    moving_k: float = 0.0,
    standing: bool = True,
) -> tuple:
    """(present rule, predicted rule) sides for robots at ROBOT_X with ``offset`` [m]."""
    planner = straight_planner("priority_active")
    n = len(offset)
    progress = np.full(n, ROBOT_X / SPEED)
    off = np.array(offset)
    args = (tracks, planner.ctx, progress, off, planner.inner.safe_m, 3.0, 3.5, 2)
    predicted = detour.predicted_side(*args, predict_s, 0.1, None, moving_k, standing)
    return detour.cluster_side(*args), predicted


def test_a_crossing_disc_is_passed_behind_not_ahead() -> None:
    # 1 m ahead, 0.1 m right of the path, crossing to the left at 0.2 m/s: by the present
    # positions the left is the smaller move (ahead of the disc), by the predicted band
    # (-0.1 m now, +0.61 m when reached 3.6 s later) the right, behind it
    present, predicted = _sides(_tracks([[(ROBOT_X + 1.0, -0.1, 0.0, 0.2)]]), [0.0])
    assert present[0] == 1.0 and predicted[0] == -1.0
    # crossing the other way: the mirror image
    present, predicted = _sides(_tracks([[(ROBOT_X + 1.0, 0.1, 0.0, -0.2)]]), [0.0])
    assert present[0] == -1.0 and predicted[0] == 1.0
    # standing (below static_speed_m_s): no band, the two rules agree
    present, predicted = _sides(_tracks([[(ROBOT_X + 1.0, -0.1, 0.0, 0.05)]]), [0.0])
    assert present[0] == predicted[0] == 1.0


def test_a_track_beyond_a_free_lane_does_not_count() -> None:
    # one disc just left of the path, another far right: the lane between them is free
    # 0.4 m right of the robot; the present rule must pass both and goes left
    tracks = _tracks([[(ROBOT_X + 1.0, 0.1, 0.0, 0.0), (ROBOT_X + 1.0, -2.0, 0.0, 0.0)]])
    present, predicted = _sides(tracks, [0.0])
    assert present[0] == 1.0 and predicted[0] == -1.0


def test_a_track_receding_behind_the_robot_is_left_out() -> None:
    # beside the robot (0.2 m behind) on its right, moving back along the path, and a disc
    # 1 m ahead just left of the path: alone, the disc ahead is passed on its right (0.45 m
    # down against 0.55 m up); were the receding one counted, the right would need 1.1 m
    ahead = (ROBOT_X + 1.0, 0.05, 0.0, 0.0)
    behind = (ROBOT_X - 0.2, -0.6, -0.2, 0.0)
    _, alone = _sides(_tracks([[ahead]]), [0.0])
    _, both = _sides(_tracks([[ahead, behind]]), [0.0])
    assert alone[0] == both[0] == -1.0
    # the same track moving forward along the path is counted (it keeps up with the robot)
    _, kept = _sides(_tracks([[(ROBOT_X + 1.0, 0.3, 0.0, 0.0), (ROBOT_X - 0.2, -0.6, 0.2, 0.0)]]),
                     [0.0])  # fmt: skip
    present, _ = _sides(_tracks([[(ROBOT_X + 1.0, 0.3, 0.0, 0.0)]]), [0.0])
    assert present[0] == -1.0 and kept[0] == 1.0


def test_with_its_own_lane_free_or_no_track_the_present_rule_decides() -> None:
    tracks = _tracks([[(ROBOT_X + 1.0, 1.5, 0.0, 0.0)], []])
    present, predicted = _sides(tracks, [0.3, -0.4])
    np.testing.assert_array_equal(present, predicted)


def test_a_batch_equals_its_worlds_alone() -> None:
    rows = [
        [(ROBOT_X + 1.0, -0.1, 0.0, 0.2)],
        [(ROBOT_X + 1.0, 0.1, 0.0, -0.2), (ROBOT_X + 2.0, -0.5, 0.1, 0.1)],
        [],
        [(ROBOT_X + 1.0, 0.1, 0.0, 0.0), (ROBOT_X + 1.0, -2.0, 0.0, 0.0)],
    ]
    offsets = [0.0, 0.2, -0.3, 0.0]
    _, batch = _sides(_tracks(rows), offsets)
    for i, row in enumerate(rows):
        _, alone = _sides(_tracks([row]), [offsets[i]])
        assert alone[0] == batch[i]


def _stalling(planner, tracks: Tracks) -> tuple:
    """A state whose stall watch begins a stall this tick, and the input with ``tracks``."""
    n = tracks.position_m.shape[0]
    t = ROBOT_X / SPEED
    state = planner.init(n)
    watch = replace(state.watch, since_s=np.full(n, 7.995), best_progress_s=np.full(n, t))
    state = replace(state, watch=watch, inner=replace(state.inner, progress_s=np.full(n, t)))
    base = planner.ctx.reference.sample(np.full(n, t))
    inp = PlannerInput(t, np.tile([ROBOT_X, 0.0, 0.0], (n, 1)), np.tile([SPEED, 0.0, 0.0], (n, 1)),
                       base, np.tile([1.0, 0.0], (n, 1)), tracks, np.full((n, 6), np.nan))  # fmt: skip
    return state, inp


CROSSING = [[(ROBOT_X + 0.8, -0.15, 0.0, 0.2)], [(ROBOT_X + 0.8, 0.15, 0.0, -0.2)]]
"""Two worlds: a disc crossing 0.8 m ahead to the left, one to the right."""


def test_the_stall_that_begins_passes_behind_the_crossing_disc() -> None:
    sides = {}
    for predict in (0.0, 4.0):
        planner = straight_planner("priority_active", scan_trigger="off",
                                   stall_side_predict_s=predict)  # fmt: skip
        state, inp = _stalling(planner, _tracks(CROSSING))
        new, out = planner.plan(state, inp)
        assert (out.mode != TRACKING).all()  # avoiding: the watch is not reset
        assert (new.watch.recover_s > 0.0).all() and (new.watch.count == 1).all()
        sides[predict] = new.watch.side.tolist()
    assert sides[0.0] == [1.0, -1.0]  # the present rule: ahead of each disc
    assert sides[4.0] == [-1.0, 1.0]  # predicted: behind each


def test_the_planner_with_the_option_equals_its_worlds_alone() -> None:
    planner = straight_planner("priority_active", scan_trigger="off", stall_side_predict_s=4.0)
    rows = [*CROSSING, [(ROBOT_X + 0.8, 0.0, 0.0, 0.0)]]
    state, inp = _stalling(planner, _tracks(rows))
    new, out = planner.plan(state, inp)
    for i, row in enumerate(rows):
        s1, i1 = _stalling(planner, _tracks([row]))
        n1, o1 = planner.plan(s1, i1)
        assert n1.watch.side[0] == new.watch.side[i]
        np.testing.assert_array_equal(o1.reference.pose[0], out.reference.pose[i])
        np.testing.assert_array_equal(o1.reference.velocity[0], out.reference.velocity[i])
        assert o1.mode[0] == out.mode[i]


def test_with_the_option_off_the_predicted_rule_is_never_called(monkeypatch) -> None:
    def refuse(*args, **kwargs):
        raise AssertionError("predicted_side called with the option off")

    monkeypatch.setattr(detour, "predicted_side", refuse)
    planner = straight_planner("priority_active", scan_trigger="off")
    state, inp = _stalling(planner, _tracks(CROSSING))
    new, _ = planner.plan(state, inp)
    want = detour.cluster_side(
        inp.tracks, planner.ctx, new.inner.progress_s, new.inner.offset_m, planner.inner.safe_m,
        planner.o.cluster_ahead_m, planner.o.stall_offset_m, planner.o.min_track_readings,
    )  # fmt: skip
    np.testing.assert_array_equal(new.watch.side, want)


def test_the_option_default_and_range() -> None:
    assert ActiveOptions().stall_side_predict_s == 0.0
    assert ActiveOptions().stall_side_moving_k == 0.0
    assert ActiveOptions().stall_side_standing is True
    with pytest.raises(ValueError, match="stall_side_predict_s"):
        ActiveOptions(stall_side_predict_s=-1.0)
    with pytest.raises(ValueError, match="stall_side_moving_k"):
        ActiveOptions(stall_side_moving_k=-1.0)


def test_a_larger_reported_disc_closes_the_lane_beside_it() -> None:
    # discs 0.1 m left and 1.0 m right of the path, 1 m ahead: with the assumed radius the lane
    # 0.4 m right of the robot is free (right: 0.4 m, left: 0.6 m); a reported radius of
    # 0.45 m (0.3 m more) on the first closes it, and the left is nearer (0.9 m against 1.5 m)
    tracks = _tracks([[(ROBOT_X + 1.0, 0.1, 0.0, 0.0), (ROBOT_X + 1.0, -1.0, 0.0, 0.0)]])
    planner = straight_planner("priority_active", stall_side_predict_s=4.0)
    state = planner.init(1)
    state = replace(state, inner=replace(state.inner, progress_s=np.array([ROBOT_X / SPEED])))
    inp = PlannerInput(ROBOT_X / SPEED, np.array([[ROBOT_X, 0.0, 0.0]]), np.zeros((1, 3)),
                       planner.ctx.reference.sample(np.array([ROBOT_X / SPEED])),
                       np.array([[1.0, 0.0]]), tracks, np.full((1, 6), np.nan))  # fmt: skip
    assert planner.detours.side(inp, state.inner)[0] == -1.0
    sized = replace(tracks, radius_m=np.array([[0.45, np.nan]]))
    assert planner.detours.side(replace(inp, tracks=sized), state.inner)[0] == 1.0
    # with track_radius "assumed" the reported radius is not read
    assumed = straight_planner("priority_active", stall_side_predict_s=4.0, track_radius="assumed")
    assert assumed.detours.side(replace(inp, tracks=sized), state.inner)[0] == -1.0


def test_with_moving_k_the_standing_tracks_make_one_block() -> None:
    # two standing discs 0.1 m left and 1.0 m right of the path: their bands leave a lane
    # 0.4 m right of the robot, which the block (item 4's cluster) closes: left, as item 4
    pair = [(ROBOT_X + 1.0, 0.1, 0.0, 0.0), (ROBOT_X + 1.0, -1.0, 0.0, 0.0)]
    present, lanes = _sides(_tracks([pair]), [0.0])
    _, block = _sides(_tracks([pair]), [0.0], moving_k=3.0)
    assert lanes[0] == -1.0 and block[0] == present[0] == 1.0
    # a crossing disc is not part of the block: with one standing disc far right the lane
    # between them is kept, behind the crossing disc
    crossing = (ROBOT_X + 1.0, -0.1, 0.0, 0.2)
    far = (ROBOT_X + 1.0, -2.0, 0.0, 0.0)
    present, kept = _sides(_tracks([[crossing, far]]), [0.0], moving_k=3.0)
    assert present[0] == 1.0 and kept[0] == -1.0
    # the same crossing track with an unsure velocity (sigma_v 0.1 m/s: 3 sigma above its
    # 0.2 m/s) joins the block, which spans both and leaves the left
    cov = np.zeros((1, 2, 4, 4))
    cov[0, 0, 2, 2] = cov[0, 0, 3, 3] = 0.01
    unsure = replace(_tracks([[crossing, far]]), covariance=cov)
    _, held = _sides(unsure, [0.0], moving_k=3.0)
    assert held[0] == 1.0


def test_without_stall_side_standing_a_standing_track_keeps_the_present_rule() -> None:
    crossing = (ROBOT_X + 1.0, -0.1, 0.0, 0.2)
    far = (ROBOT_X + 1.0, -2.0, 0.0, 0.0)  # standing, far right beyond a free lane
    present, free = _sides(_tracks([[crossing, far]]), [0.0])
    assert present[0] == 1.0 and free[0] == -1.0
    _, gated = _sides(_tracks([[crossing, far]]), [0.0], standing=False)
    assert gated[0] == present[0]
    _, alone = _sides(_tracks([[crossing]]), [0.0], standing=False)
    assert alone[0] == -1.0  # every track moving: the predicted rule
