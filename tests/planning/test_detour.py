"""priority_active's stall recovery: the side orders, the side chosen for a cluster, the watch
that alternates sides, and that a recovering world is decided by its side's planner."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest
from priority_helpers import one_track_input, straight_planner

from mecanav.perception.base import Tracks
from mecanav.planning.avoidance import detour, stall
from mecanav.planning.avoidance.priority_options import BACK, FINE_ORDERS, STOP, YIELD
from mecanav.types import AVOIDING, STALLED

DT = 0.02


def test_a_side_order_ranks_that_side_shallowest_first_then_the_rest() -> None:
    names = straight_planner("priority_predictive").names
    left = detour.side_order(names, 1.0, back_first=False)
    assert sorted(map(str, left)) == sorted(map(str, names))  # a permutation
    assert left[:6] == (22.5, 45.0, 67.5, 90.0, 0.0, YIELD)
    assert left[6:8] == (BACK, STOP)
    assert left[8:] == (-22.5, -45.0, -67.5, -90.0)
    right = detour.side_order(names, -1.0, back_first=True)
    assert right[:5] == (BACK, -22.5, -45.0, -67.5, -90.0)
    assert set(right[-4:]) == {22.5, 45.0, 67.5, 90.0}
    assert set(detour.side_orders(names, 1.0, False)) == set(FINE_ORDERS)


def _tracks(lateral: list[float], along: float = 1.0) -> Tracks:
    """Static tracks at x = 3 + along, y = each lateral, one world."""
    k = len(lateral)
    pos = np.array([[[3.0 + along, y] for y in lateral]])
    return Tracks(
        track_id=np.arange(k)[None], position_m=pos, velocity_m_s=np.zeros((1, k, 2)),
        covariance=np.zeros((1, k, 4, 4)), age_s=np.ones((1, k)),
        n_readings=np.full((1, k), 5), last_seen_s=np.zeros((1, k)),
        direction=np.zeros((1, k), dtype=np.int8),
    )  # fmt: skip


def _side(tracks: Tracks, offset: float, room: float = 3.5, progress: float = 3.0 / 0.28):
    planner = straight_planner("priority_active")
    return detour.cluster_side(
        tracks, planner.ctx, np.array([progress]), np.array([offset]), planner.inner.safe_m,
        3.0, room, 2,
    )[0]  # fmt: skip


def test_the_cluster_is_passed_on_the_side_needing_the_smaller_move() -> None:
    assert _side(_tracks([0.3, 0.6]), 0.0) == -1.0  # cluster on the left: pass right
    assert _side(_tracks([-0.3, -0.6]), 0.0) == 1.0
    # the robot is already far right: the right is nearer even for a cluster across the path
    assert _side(_tracks([-0.4, 0.0, 0.4]), -1.0) == -1.0
    # the right is the smaller move from where the robot is, but beyond the recovery's room
    assert _side(_tracks([-1.6, 0.0]), -1.0) == -1.0
    assert _side(_tracks([-1.6, 0.0]), -1.0, room=2.0) == 1.0
    # nothing ahead (the track is behind): the other side of where the robot is
    assert _side(_tracks([0.3], along=-2.0), 0.5) == -1.0
    assert _side(_tracks([0.3], along=-2.0), -0.5) == 1.0


def test_each_stall_of_a_world_takes_the_other_side_of_the_one_before() -> None:
    s = stall.stall_init(2)
    mode = np.full(2, AVOIDING, dtype=np.int8)
    first = np.array([-1.0, 1.0])
    sides, counts = [], []
    for _ in range(int(40.0 / DT)):
        s = stall.stall_step(s, np.zeros(2), mode, DT, 8.0, 0.5, 3.0, first)
        if not sides or s.count[0] != counts[-1]:
            sides.append(s.side.copy())
            counts.append(s.count[0])
    assert counts[-1] == 4  # every 8 s without progress
    np.testing.assert_array_equal(sides[1], first)
    np.testing.assert_array_equal(sides[2], -first)
    np.testing.assert_array_equal(sides[3], first)


def test_a_recovering_world_is_decided_by_its_sides_planner_and_recorded_as_stalled() -> None:
    planner = straight_planner("priority_active", scan_trigger="off")
    inp = one_track_input(planner, (3.45, 0.05), age_s=2.0)  # just ahead, a little left
    state = planner.init(1)
    state = replace(state, inner=replace(state.inner, progress_s=np.array([inp.t_s])))
    for side, sign in ((1.0, 1.0), (-1.0, -1.0)):
        watch = replace(state.watch, recover_s=np.array([5.0]), side=np.array([side]))
        _, out = planner.plan(replace(state, watch=watch), inp)
        assert out.mode[0] == STALLED
        lateral = out.reference.velocity[0, 1]
        assert np.sign(lateral) == sign  # moves toward its side, whatever the track's side
    _, out = planner.plan(state, inp)
    assert out.mode[0] != STALLED  # not recovering: the predictive planner's decision


@pytest.mark.parametrize("back", [True, False])
def test_the_recovery_planners_share_the_candidates(back: bool) -> None:
    planner = straight_planner("priority_active")
    for (b, _), p in planner.detours.planners.items():
        assert p.names == planner.inner.names
        assert p.o.max_offset_m == planner.o.stall_offset_m
        assert (p.names[p.orders[0][0]] == BACK) == b


def test_with_cluster_sides_every_stall_takes_the_side_named_then() -> None:
    s = stall.stall_init(1)
    mode = np.full(1, AVOIDING, dtype=np.int8)
    for k in range(int(30.0 / DT)):
        first = np.array([1.0 if k * DT < 12.0 else -1.0])
        s = stall.stall_step(s, np.zeros(1), mode, DT, 8.0, 0.5, 3.0, first, alternate=False)
        if k * DT == pytest.approx(10.0):
            assert s.count[0] == 1 and s.side[0] == 1.0
    assert s.count[0] == 3 and s.side[0] == -1.0  # at 16 s and 24 s: the side named then


def test_an_unknown_stall_sides_value_is_refused() -> None:
    from mecanav.planning.avoidance.active_options import ActiveOptions

    assert ActiveOptions().stall_sides == "cluster"
    with pytest.raises(ValueError, match="stall_sides"):
        ActiveOptions(stall_sides="random")
    with pytest.raises(ValueError, match="backoff_s"):
        ActiveOptions(backoff_s=-1.0)
