"""priority_active: the heading scan, the speed limited to what has been seen, and that without
sonars it is priority_predictive."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from mecanav.model.params import RobotParams
from mecanav.planning.avoidance.base import PlannerContext, PlannerInput, make_planner
from mecanav.planning.reference import TimedPolyline
from mecanav.sensing.base import Readings
from mecanav.sensing.layout import SonarLayout

SPEED = 0.28
DT = 0.02
PAPER = SonarLayout.paper()


def _context(layout: SonarLayout | None = PAPER) -> PlannerContext:
    ref = TimedPolyline(np.array([[0.0, 0.0], [8.0, 0.0]]), speed_m_s=SPEED)
    return PlannerContext(ref, RobotParams(), layout, DT)


def _run(planner, ticks: int, ranges: float | None = np.nan, n: int = 1, tracks_at=None):
    """Ticks with the robot exactly on its reference; every sonar fires each tick with
    ``ranges`` (None: no readings); ``tracks_at(t)`` gives the tick's tracks (None: none).
    Returns the outputs."""
    state, outs = planner.init(n), []
    pose, vel = np.zeros((n, 3)), np.zeros((n, 3))
    layout = SonarLayout.paper()
    for k in range(ticks):
        t = k * DT
        base = planner.ctx.reference.sample(np.full(n, t))
        readings = None
        if ranges is not None and planner.ctx.sonar_layout is not None:
            readings = Readings(np.full((n, 6), ranges), np.ones((n, 6), bool), layout)
        tracks = None if tracks_at is None else tracks_at(t)
        inp = PlannerInput(
            t, pose, vel, base, np.tile([1.0, 0.0], (n, 1)), tracks,
            None if readings is None else readings.ranges_m, readings,
        )  # fmt: skip
        state, out = planner.plan(state, inp)
        outs.append(out)
        pose, vel = out.reference.pose.copy(), out.reference.velocity.copy()
    return outs


def test_without_sonars_it_is_priority_predictive() -> None:
    ctx = _context(None)
    active = _run(make_planner("priority_active", {}, ctx), 60, None)
    predictive = _run(make_planner("priority_predictive", {}, ctx), 60, None)
    for a, p in zip(active, predictive, strict=True):
        np.testing.assert_array_equal(a.reference.pose, p.reference.pose)
        np.testing.assert_array_equal(a.mode, p.mode)


def test_always_scan_oscillates_the_heading_within_its_amplitude() -> None:
    planner = make_planner(
        "priority_active",
        {"scan_trigger": "always", "scan_period_s": 2.0, "rear_look": False},  # the scan alone
        _context(),
    )
    outs = _run(planner, 400)
    heading = np.array([o.reference.pose[0, 2] for o in outs])
    rate = np.array([o.reference.velocity[0, 2] for o in outs])
    amp = np.deg2rad(planner.o.scan_amplitude_deg)
    assert heading.max() > 0.95 * amp and heading.min() < -0.95 * amp
    assert np.abs(heading).max() <= amp + 1e-9
    # the reference's heading rate is the derivative of its heading
    np.testing.assert_allclose((heading[2:] - heading[:-2]) / (2 * DT), rate[1:-1], atol=0.03)
    # the robot keeps translating along the path while it turns
    x = np.array([o.reference.pose[0, 0] for o in outs])
    assert np.all(np.diff(x) > 0)


def test_off_scan_keeps_the_path_heading() -> None:
    planner = make_planner(
        "priority_active", {"scan_trigger": "off", "rear_look": False}, _context()
    )
    heading = np.array([o.reference.pose[0, 2] for o in _run(planner, 300)])
    np.testing.assert_array_equal(heading, 0.0)


def _along_speed(outs) -> np.ndarray:
    return np.array([o.reference.velocity[0, 0] for o in outs])


def test_speed_falls_when_nothing_is_verified_and_recovers_when_seen() -> None:
    opts = {"scan_trigger": "off", "min_speed_fraction": 0.3, "speed_limit": True}
    blind = _along_speed(_run(make_planner("priority_active", opts, _context()), 150, None))
    assert blind[-1] == pytest.approx(0.3 * SPEED, rel=1e-6)
    # the brake is no harder than the deceleration the limit counts on
    assert np.min(np.diff(blind)) / DT >= -0.8 - 1e-6
    # seen free all round by a sonar ring covering every bearing: back to the nominal speed
    ring = SonarLayout.from_degrees([(a, a) for a in range(0, 360, 5)])
    planner = make_planner("priority_active", opts, replace(_context(ring)))
    state, pose = planner.init(1), np.zeros((1, 3))
    for k in range(150):
        base = planner.ctx.reference.sample(np.array([k * DT]))
        rd = Readings(np.full((1, 72), np.nan), np.ones((1, 72), bool), ring)
        inp = PlannerInput(k * DT, pose, np.zeros((1, 3)), base, np.array([[1.0, 0.0]]), None,
                           rd.ranges_m, rd)  # fmt: skip
        state, out = planner.plan(state, inp)
        pose = out.reference.pose.copy()
    assert out.reference.velocity[0, 0] == pytest.approx(SPEED, rel=1e-6)


def test_stale_trigger_scans_only_while_sectors_ahead_are_unverified() -> None:
    planner = make_planner("priority_active", {"scan_trigger": "stale"}, _context())
    heading = np.array([o.reference.pose[0, 2] for o in _run(planner, 200)])
    assert np.abs(heading).max() > 0.1  # the gaps between the cones are stale: it scans
    ring = SonarLayout.from_degrees([(a, a) for a in range(0, 360, 5)])
    planner = make_planner("priority_active", {"scan_trigger": "stale"}, _context(ring))
    state, pose = planner.init(1), np.zeros((1, 3))
    for k in range(200):
        base = planner.ctx.reference.sample(np.array([k * DT]))
        rd = Readings(np.full((1, 72), np.nan), np.ones((1, 72), bool), ring)
        inp = PlannerInput(k * DT, pose, np.zeros((1, 3)), base, np.array([[1.0, 0.0]]), None,
                           rd.ranges_m, rd)  # fmt: skip
        state, out = planner.plan(state, inp)
        pose = out.reference.pose.copy()
        assert abs(out.reference.pose[0, 2]) < 1e-12  # everything seen: no scan


def test_a_world_without_progress_stalls_and_recovers_for_a_while() -> None:
    from mecanav.planning.avoidance import stall
    from mecanav.types import AVOIDING, TRACKING

    s = stall.stall_init(2)
    progress = np.zeros(2)
    mode = np.array([AVOIDING, TRACKING], dtype=np.int8)
    started = None
    for k in range(600):
        s = stall.stall_step(s, progress, mode, DT, 8.0, 0.5, 3.0)
        if started is None and s.recover_s[0] > 0:
            started = k
    assert started == pytest.approx(8.0 / DT, abs=1)
    assert s.recover_s[1] == 0.0  # tracking never stalls
    # progress resets the watch
    s = stall.stall_step(stall.stall_init(1), np.array([1.0]), mode[:1], DT, 8.0, 0.5, 3.0)
    assert s.since_s[0] == 0.0 and s.best_progress_s[0] == 1.0


def test_take_and_put_touch_only_the_chosen_worlds() -> None:
    from mecanav.planning.avoidance import stall

    planner = make_planner("priority_active", {}, _context())
    state = planner.init(5)
    idx = np.array([1, 3])
    part = stall.take(state.inner, idx, 5)
    assert part.progress_s.shape == (2,)
    moved = replace(part, progress_s=part.progress_s + 1.0)
    back = stall.put(state.inner, idx, moved, 5)
    np.testing.assert_array_equal(back.progress_s, [0.0, 1.0, 0.0, 1.0, 0.0])
    np.testing.assert_array_equal(state.inner.progress_s, 0.0)


def test_sensors_the_monitor_does_not_trust_verify_nothing() -> None:
    planner = make_planner("priority_active", {"scan_trigger": "off"}, _context())
    state = planner.init(1)
    rd = Readings(np.full((1, 6), np.nan), np.ones((1, 6), bool), PAPER)
    base = planner.ctx.reference.sample(np.zeros(1))
    for ok, expect_seen in ((np.zeros((1, 6), bool), False), (None, True)):
        inp = PlannerInput(0.0, np.zeros((1, 3)), np.zeros((1, 3)), base, np.array([[1.0, 0.0]]),
                           None, rd.ranges_m, rd, ok)  # fmt: skip
        new, _ = planner.plan(state, inp)
        assert bool(np.isfinite(new.record.seen_s).any()) == expect_seen
