"""priority_active with a failed sensor: the scan and the speed limit that apply only in the
worlds in which the health monitor holds a sensor failed."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest
from priority_helpers import one_track_input, straight_planner

from mecanav.planning.avoidance import stall
from mecanav.planning.avoidance.base import PlannerInput
from mecanav.sensing.base import Readings
from mecanav.sensing.layout import SonarLayout

PAPER = SonarLayout.paper()


def _ticks(
    planner, inp: PlannerInput, ok: np.ndarray | None, ticks: int, fired: bool = True
) -> list:
    """Outputs of ``ticks`` ticks from ``inp``: every sensor silent (fired) or none fired."""
    n = inp.pose.shape[0]
    state, outs = planner.init(n), []
    rd = Readings(np.full((n, 6), np.nan), np.full((n, 6), fired), PAPER)
    for k in range(ticks):
        t = inp.t_s + k * 0.02
        base = planner.ctx.reference.sample(np.full(n, t))
        step = replace(inp, t_s=t, base=base, readings=rd, sensor_ok=ok)
        state, out = planner.plan(state, step)
        outs.append(out)
    return outs


def test_failed_scan_and_speed_limit_follow_the_monitor() -> None:
    opts = {"scan_trigger": "off", "failed_scan": True, "failed_speed_limit": True}
    opts["rear_look"] = False  # the scan alone turns the heading
    planner = straight_planner("priority_active", **opts)
    inp = one_track_input(planner, (20.0, 5.0), age_s=2.0, robot_x=1.0)
    ok = np.ones((1, 6), bool)
    healthy = _ticks(planner, inp, ok, 400, fired=False)
    assert all(o.reference.pose[0, 2] == 0.0 for o in healthy)
    nominal = healthy[-1].reference.velocity[0, 0]
    ok[0, 1] = False
    failed = _ticks(planner, inp, ok, 400, fired=False)
    heading = np.array([o.reference.pose[0, 2] for o in failed])
    assert np.abs(heading).max() > 0.1  # it scans
    # nothing ahead was verified (no sensor fired): only the world with a failed sensor slows
    assert nominal == pytest.approx(0.28)
    assert failed[-1].reference.velocity[0, 0] < 0.9 * nominal


def test_defaults_change_nothing_while_every_sensor_is_trusted() -> None:
    on = straight_planner("priority_active")
    off = straight_planner("priority_active", failed_scan=False, failed_speed_limit=False)
    assert on.o.failed_scan and on.o.failed_speed_limit
    for ok in (None, np.ones((1, 6), bool)):
        a = _ticks(on, one_track_input(on, (4.2, 0.4), age_s=2.0), ok, 200)
        b = _ticks(off, one_track_input(off, (4.2, 0.4), age_s=2.0), ok, 200)
        for x, y in zip(a, b, strict=True):
            np.testing.assert_array_equal(x.reference.pose, y.reference.pose)
            np.testing.assert_array_equal(x.reference.velocity, y.reference.velocity)


def test_a_failed_sensor_in_one_world_leaves_the_other_worlds_alone() -> None:
    planner = straight_planner("priority_active", scan_trigger="off")
    one = one_track_input(planner, (20.0, 5.0), age_s=2.0, robot_x=1.0)
    two = stall.take(one, np.array([0, 0]), 1)
    ok = np.ones((2, 6), bool)
    ok[1, 0] = False
    batch = _ticks(planner, two, ok, 300, fired=False)
    healthy = _ticks(planner, one, ok[:1], 300, fired=False)
    failed = _ticks(planner, one, ok[1:], 300, fired=False)
    for b, h, f in zip(batch, healthy, failed, strict=True):
        np.testing.assert_array_equal(b.reference.pose[0], h.reference.pose[0])
        np.testing.assert_array_equal(b.reference.pose[1], f.reference.pose[0])
    assert np.abs([f.reference.pose[0, 2] for f in failed]).max() > 0.1
