"""priority_active's way to the goal after the path's end (planning/avoidance/priority_active_goal.py):
``static_clutter`` episodes whose detour reached the end out on one side, with a disc behind
the end within the safety distance of the sideways way back."""

from __future__ import annotations

import numpy as np
from test_active_clutter import _clearance, _clutter

from mecanav.planning.avoidance.priority_active_goal import fan_angles_rad
from mecanav.types import AVOIDING, RETURNING, STALLED


def test_fan_turns_alternate_and_stop_at_a_right_angle() -> None:
    assert np.allclose(
        np.rad2deg(fan_angles_rad(22.5)), [0, 22.5, -22.5, 45, -45, 67.5, -67.5, 90, -90]
    )
    assert np.allclose(np.rad2deg(fan_angles_rad(90.0)), [0, 90, -90])


def test_detour_that_ends_out_on_a_side_reaches_the_goal() -> None:
    # seed 200 episode 103, oracle tracker: the detour passes a 0.35 m disc at (7.40, -0.83)
    # on its right and reaches the path's end at (8.00, -1.56); the sideways way back passes
    # 0.60 m from the disc's centre, 0.69 m are needed, so without the way to the goal the
    # robot stays there avoiding until the time limit
    rec_off, _ = _clutter([(200, 103)], {"goal_approach": False}, "oracle")
    assert not rec_off.reached_goal[0]
    end_xy = rec_off.channels["state"][-1, 0, :2]
    assert abs(end_xy[0] - 8.0) < 0.02 and end_xy[1] < -1.5
    assert rec_off.channels["mode"][-1, 0] == AVOIDING

    rec, scenarios = _clutter([(200, 103)], {"goal_approach": True}, "oracle")
    assert rec.reached_goal[0]
    arrival = float(rec.t[int(rec.arrival_index[0])])
    assert arrival < 0.75 * scenarios[0].simulation.duration_s  # 39.4 s of 58.1 s measured
    assert _clearance(rec, scenarios)[0] >= 0.10
    # it went past the goal line (beyond x = 8 m) to open the way, and came back to the goal
    xs = rec.channels["state"][: int(rec.arrival_index[0]) + 1, 0, 0]
    assert xs.max() > 8.02
    assert rec.channels["mode"][int(rec.arrival_index[0]) - 1, 0] == RETURNING


def test_kalman_cases_that_timed_out_at_the_end_reach_the_goal() -> None:
    # seed 200 episode 103 and seed 300 episode 81 (kalman): both timed out returning with the
    # way back held at the path's end (offsets -1.57 and 3.17 m)
    cases = [(200, 103), (300, 81)]
    # (the error floor for moving tracks off, as when these cases were read)
    no_floor = {"track_error_m": 0.0, "track_error_rate_m_s": 0.0}
    rec, scenarios = _clutter(cases, {"goal_approach": True, **no_floor}, "kalman")
    assert rec.reached_goal.all()
    assert (_clearance(rec, scenarios) > 0.0).all()
    modes = rec.channels["mode"]
    for w in range(len(cases)):
        assert modes[int(rec.arrival_index[w]) - 1, w] not in (AVOIDING, STALLED)
