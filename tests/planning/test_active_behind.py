"""priority_active from behind: the rear look turns a side sonar to the sector behind, and the
robot gives way sideways to a track that overtakes it, per world and with no contact."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from test_priority_active import _context, _run

from mecanav.perception.base import Tracks
from mecanav.planning.avoidance import behind
from mecanav.planning.avoidance.active_options import ActiveOptions
from mecanav.planning.avoidance.base import PlannerInput, make_planner
from mecanav.scenario.build import build_batch
from mecanav.scenario.families import make_family
from mecanav.scenario.overrides import apply_overrides, with_methods
from mecanav.sim.simulator import run
from mecanav.types import AVOIDING

DT = 0.02
SPEED = 0.28


def test_the_rear_look_turns_a_side_sonar_back_and_returns() -> None:
    planner = make_planner("priority_active", {"scan_trigger": "off"}, _context())
    o = planner.o
    outs = _run(planner, 500)  # silent sonars: what a cone covers is verified free
    heading = np.array([out.reference.pose[0, 2] for out in outs])
    rate = np.array([out.reference.velocity[0, 2] for out in outs])
    look = np.deg2rad(o.rear_look_deg)
    # nothing is verified behind at the start: after rear_stale_s the heading turns
    first = np.flatnonzero(np.abs(heading) > 1e-9)[0] * DT
    assert first == pytest.approx(o.rear_stale_s, abs=1.5 * DT)
    assert np.abs(heading).max() == pytest.approx(look, abs=1e-6)
    assert np.abs(heading).max() <= look + 1e-9
    # turned, the silent side sonar verifies the rear: the look ends and the heading returns
    turned = np.flatnonzero(np.abs(heading) > look - 1e-6)
    back = np.flatnonzero(np.abs(heading[turned[0] :]) < 1e-9)
    assert back.size and (turned[-1] - turned[0]) * DT >= o.rear_hold_s - DT
    np.testing.assert_allclose((heading[2:] - heading[:-2]) / (2 * DT), rate[1:-1], atol=0.02)
    # the base keeps translating along its path while it turns
    x = np.array([out.reference.pose[0, 0] for out in outs])
    assert np.all(np.diff(x[10:]) > 0)
    off = make_planner("priority_active", {"scan_trigger": "off", "rear_look": False}, _context())
    np.testing.assert_array_equal([out.reference.pose[0, 2] for out in _run(off, 300)], 0.0)


def _tracks(xy: list[tuple[float, float]], vel: list[tuple[float, float]]) -> Tracks:
    """Mature tracks of one world at ``xy`` moving at ``vel``, well measured."""
    k = len(xy)
    return Tracks(
        track_id=np.arange(k)[None], position_m=np.array([xy], float),
        velocity_m_s=np.array([vel], float), covariance=np.zeros((1, k, 4, 4)),
        age_s=np.full((1, k), 3.0), n_readings=np.full((1, k), 20),
        last_seen_s=np.zeros((1, k)), direction=np.zeros((1, k), dtype=np.int8),
    )  # fmt: skip


def _threats(tracks: Tracks, robot_x: float = 3.0) -> tuple[np.ndarray, ...]:
    o = ActiveOptions()
    u, normal = np.array([[1.0, 0.0]]), np.array([[0.0, 1.0]])
    pose, vel = np.array([[robot_x, 0.0, 0.0]]), np.array([[SPEED, 0.0, 0.0]])
    safe = np.full(tracks.track_id.shape, 0.5)
    return behind.threats(tracks, pose[:, :2], u, normal, pose, vel, np.zeros(1), safe, o)


def test_only_a_faster_track_behind_on_a_meeting_line_blocks() -> None:
    tracks = _tracks(
        [(1.5, 0.1), (1.5, 1.5), (1.5, 0.0), (4.0, 0.0), (1.5, -0.1)],
        [(0.5, 0.0), (0.5, 0.0), (0.2, 0.0), (0.5, 0.0), (4.0, 0.0)],
    )
    blocking, band, alongside, closing, pass_s = _threats(tracks)
    # on the path's line and faster: blocks; 1.5 m aside: closes in but does not block;
    # slower than the robot: neither; ahead: alongside only; at 4 m/s: an artefact
    np.testing.assert_array_equal(blocking[0], [True, False, False, False, False])
    np.testing.assert_array_equal(closing[0], [True, True, False, False, False])
    np.testing.assert_array_equal(alongside[0], [True, False, False, True, False])
    assert band.shape == (2, 1, 5) and band[0, 0, 0] <= 0.1 <= band[1, 0, 0]
    # the first track is clear ahead after closing 1.5 m + safety + trigger + 0.1 at 0.22 m/s
    assert pass_s[0, 0] == pytest.approx((1.5 + 0.5 + 0.5 + 0.1) / (0.5 - SPEED))


def test_giving_way_takes_the_side_of_the_smaller_move_and_only_moves_outward() -> None:
    o = ActiveOptions()
    s = behind.give_way_init(1)
    blocking = np.array([[True]])
    band = np.full((2, 1, 1), 0.2)  # the overtaker's line is 0.2 m left of the path
    safe, offset, never = np.full((1, 1), 0.5), np.zeros(1), np.ones(1, bool)
    args = (np.zeros((1, 1), bool), np.full((1, 1), 5.0), safe, offset)
    s = behind.give_way_step(s, blocking, band, *args, 0.0, o, never)
    assert s.active[0] and s.side[0] == -1.0
    assert s.target_m[0] == pytest.approx(0.2 - 0.5 - o.give_way_margin_m)
    assert s.until_s[0] == pytest.approx(5.0)  # the predicted pass
    # a later estimate nearer the path does not bring the target back in
    s2 = behind.give_way_step(s, blocking, band + 0.3, *args, 0.1, o, never)
    assert s2.target_m[0] == s.target_m[0] and s2.side[0] == -1.0
    # the side away from the line, whichever it is
    s3 = behind.give_way_step(behind.give_way_init(1), blocking, -band, *args, 0.0, o, never)
    assert s3.side[0] == 1.0 and s3.target_m[0] == pytest.approx(-0.2 + 0.5 + o.give_way_margin_m)
    # the threat gone, it lasts until the predicted pass, then ends
    quiet = (np.zeros((1, 1), bool), band, np.zeros((1, 1), bool), np.full((1, 1), np.inf))
    assert behind.give_way_step(s, *quiet, safe, offset, 4.9, o, never).active[0]
    assert not behind.give_way_step(s, *quiet, safe, offset, 5.1, o, never).active[0]


def _overtaker_input(planner, t: float, n: int, overtaken: np.ndarray, state) -> PlannerInput:
    """World i on its reference at progress t; an overtaker 1.5 m behind at 0.5 m/s on the
    path's line in the worlds ``overtaken``, nothing elsewhere."""
    x = SPEED * t
    pos = np.where(overtaken[:, None], [x - 1.5, 0.05], [x - 1.5, 3.0])[:, None, :]
    tracks = Tracks(
        track_id=np.zeros((n, 1), int), position_m=pos, velocity_m_s=np.tile([0.5, 0.0], (n, 1, 1)),
        covariance=np.zeros((n, 1, 4, 4)), age_s=np.full((n, 1), 2.0),
        n_readings=np.full((n, 1), 20), last_seen_s=np.zeros((n, 1)),
        direction=np.zeros((n, 1), dtype=np.int8),
    )  # fmt: skip
    tracks = dataclasses.replace(tracks, track_id=np.where(overtaken[:, None], 0, -1))
    base = planner.ctx.reference.sample(np.full(n, t))
    ref = state.inner.progress_s
    pose = planner.ctx.reference.sample(ref).pose
    return PlannerInput(t, pose, np.tile([SPEED, 0.0, 0.0], (n, 1)), base,
                        np.tile([1.0, 0.0], (n, 1)), tracks, np.full((n, 6), np.nan))  # fmt: skip


def test_a_world_gives_way_and_the_others_do_not_depend_on_it() -> None:
    planner = make_planner("priority_active", {}, _context())
    n, ticks = 3, 150
    overtaken = np.array([False, True, False])
    state, batch = planner.init(n), []
    single, alone = planner.init(1), []
    for k in range(ticks):
        t = 1.0 + k * DT
        state, out = planner.plan(state, _overtaker_input(planner, t, n, overtaken, state))
        single, out1 = planner.plan(single, _overtaker_input(planner, t, 1, overtaken[1:2], single))
        batch.append(out)
        alone.append(out1)
    for field in ("active", "side", "target_m", "until_s"):
        assert getattr(state.give_way, field).shape == (n,)
    for field in ("stale_s", "looking", "look_s", "gain", "side"):
        assert getattr(state.look, field).shape == (n,)
    assert state.give_way.active.tolist() == [False, True, False]
    assert state.give_way.target_m[1] < -0.5  # away from the overtaker's line (0.05 m left)
    assert all(out.mode[1] == AVOIDING for out in batch[1:])
    assert state.inner.offset_m[1] < -0.2 and state.inner.offset_m[0] == 0.0
    # world 1 alone does exactly what it does among the others
    for a, b in zip(batch, alone, strict=True):
        np.testing.assert_array_equal(a.reference.pose[1], b.reference.pose[0])
        np.testing.assert_array_equal(a.mode[1], b.mode[0])


def _simulate(perception: str, options: dict) -> tuple:
    """Episodes 1 and 10 of ``overtaken`` (benchmark seed 100) run as one batch."""
    family = make_family("overtaken")
    scenarios = [
        apply_overrides(
            with_methods(family.episode(100, i).scenario, "priority_active", perception),
            {"avoidance": options},
        )
        for i in (1, 10)
    ]
    scenarios = [
        dataclasses.replace(s, simulation=dataclasses.replace(s.simulation, record=True))
        for s in scenarios
    ]
    rec = run(build_batch(scenarios), scenarios[0].simulation)
    return rec, scenarios


def _gaps(rec, scenarios) -> np.ndarray:
    """(K, N) distance between robot and overtaker surfaces [m]."""
    xy = rec.channels["state"][:, :, :2]
    obs = rec.channels["obstacles"][:, :, 0, :2]
    radii = np.array([s.obstacles[0].radius_m for s in scenarios])
    return np.hypot(*(xy - obs).transpose(2, 0, 1)) - rec.meta["robot_radius_m"] - radii


@pytest.mark.parametrize("perception", ["kalman", "oracle"])
def test_an_overtaker_is_seen_behind_and_let_past_without_contact(perception: str) -> None:
    rec, scenarios = _simulate(perception, {})
    gaps = _gaps(rec, scenarios)
    for w in range(2):
        end = int(rec.arrival_index[w])
        assert rec.reached_goal[w]
        assert gaps[:end, w].min() > 0.0
        xy = rec.channels["state"][:end, w, :2]
        assert np.abs(xy[:, 1]).max() > 0.3  # it left its path's line to let the track past
        assert np.any(rec.channels["mode"][:end, w] == AVOIDING)
        if perception == "kalman":  # a track behind the robot, seen by a turned sonar
            pos = rec.channels["track_pos"][:end, w, :, 0]
            ids = rec.channels["track_id"][:end, w]
            behind_robot = (ids >= 0) & (pos < xy[:, None, 0] - 1.0)
            assert behind_robot.any()
            heading = rec.channels["state"][:end, w, 2]
            assert np.abs(heading).max() > np.deg2rad(80.0)
    # without the two policies both runs end in contact
    rec_off, _ = _simulate(perception, {"rear_look": False, "give_way": False})
    assert (_gaps(rec_off, scenarios).min(axis=0) < 0.0).all()
