"""The Kalman tracker's size estimate: circles fitted through each track's echo points.

The scenes are read by the real sonar array (the simulator's cone–disc geometry with its
noise), the robot driving along +x at 0.28 m/s past one disc.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from mecanav.perception import PerceptionConfig, make_tracker
from mecanav.perception.base import TrackerInput, with_kernels
from mecanav.perception.kalman import KalmanOptions
from mecanav.perception.kalman.extent import unchanged
from mecanav.sensing.base import WorldSnapshot, make_sensor
from mecanav.sensing.sonar import SonarConfig

DT = 0.02
SPEED = 0.28


def pass_by(
    extent: str, radius: float, centre: tuple[float, float], velocity=(0.0, 0.0), compiled=True
) -> list[tuple[float, object]]:
    """(robot x [m], table) at every tick of a 12 s drive past one disc."""
    sensor = make_sensor("sonar", SonarConfig())
    tracker = with_kernels(
        make_tracker(PerceptionConfig(method="kalman", options={"extent": extent}), sensor),
        compiled,
    )
    state = tracker.init(1)
    c0, vel = np.array([[centre]], dtype=float), np.array([[velocity]], dtype=float)
    out = []
    for k in range(int(12.0 / DT)):
        t = k * DT
        pose = np.array([[SPEED * t, 0.0, 0.0]])
        world = WorldSnapshot(t, c0 + vel * t, vel, np.array([[radius]]), np.ones((1, 1), bool))
        readings = sensor.read(pose, world, np.array([5], np.uint64), k, t - DT, t)
        inp = TrackerInput(t, readings, world, pose, pose, np.array([[1.0, 0.0]]))
        state = tracker.update(state, inp)
        out.append((SPEED * t, tracker.tracks(state)))
    return out


def nearest(table, xy: np.ndarray) -> int | None:
    """The slot of world 0's valid track nearest xy, or None."""
    valid = np.flatnonzero(table.valid[0])
    if not valid.size:
        return None
    d = np.hypot(*(table.position_m[0, valid] - xy).T)
    return int(valid[np.argmin(d)])


def alongside(run, centre: np.ndarray) -> list[tuple[float, float, float]]:
    """(radius, speed, distance from the true centre) of the track nearest the disc, at the
    ticks the robot drives alongside it (from 0.05 m before to 0.4 m past its centre)."""
    rows = []
    for x, table in run:
        if centre[0] - 0.05 <= x <= centre[0] + 0.4:
            k = nearest(table, centre)
            assert k is not None, f"no track at x = {x:.2f}"
            dist = float(np.hypot(*(table.position_m[0, k] - centre)))
            rows.append((float(table.radius_m[0, k]), float(table.speed_m_s[0, k]), dist))
    return rows


@pytest.mark.parametrize("radius", [0.3, 0.45])
def test_a_large_static_disc_gets_its_radius_and_no_velocity(radius: float) -> None:
    centre = np.array([2.0, 0.35 + radius])  # its rim 0.35 m beside the path
    fixed = alongside(pass_by("fixed", radius, tuple(centre)), centre)
    est = alongside(pass_by("estimated", radius, tuple(centre)), centre)
    # the filter alone: the assumed radius and a false velocity while it passes
    assert all(r == 0.15 for r, _, _ in fixed)
    assert max(s for _, s, _ in fixed) > 0.2
    # the fit: the disc's radius (at most 0.5 m), standing still, its centre nearby
    for r, s, d in est:
        assert abs(r - min(radius, 0.5)) <= 0.06
        assert s < 0.05
        assert d < 0.1


def test_a_disc_of_the_assumed_radius_keeps_about_it() -> None:
    centre = np.array([2.0, 0.5])
    est = alongside(pass_by("estimated", 0.15, tuple(centre)), centre)
    for r, s, d in est:
        assert 0.12 <= r <= 0.22 and s < 0.05 and d < 0.1


@pytest.mark.parametrize("radius", [0.15, 0.3])
def test_a_crossing_disc_keeps_the_filters_velocity(radius: float) -> None:
    """Echo points of a moving disc do not lie on one standing circle: no fit holds."""
    run = pass_by("estimated", radius, (2.0, 2.2), velocity=(0.0, -0.3))
    speeds = []
    for x, table in run:
        k = nearest(table, np.array([2.0, 2.2 - 0.3 * x / SPEED]))
        if k is not None and table.n_readings[0, k] >= 10:
            assert table.radius_m[0, k] == 0.15
            speeds.append(table.speed_m_s[0, k])
    assert len(speeds) > 100 and np.median(speeds) > 0.2


def assert_tables_agree(ta: object, tb: object, atol: float) -> None:
    """Two track tables report the same ids and directions, and positions, velocities and
    radii within ``atol``."""
    np.testing.assert_array_equal(ta.track_id, tb.track_id)
    for f in ("position_m", "velocity_m_s", "radius_m"):
        np.testing.assert_allclose(getattr(ta, f), getattr(tb, f), rtol=0, atol=atol)
    np.testing.assert_array_equal(ta.direction, tb.direction)


def test_the_compiled_fit_equals_the_numpy_fit() -> None:
    centre = (2.0, 0.65)
    a = pass_by("estimated", 0.3, centre, compiled=True)
    b = pass_by("estimated", 0.3, centre, compiled=False)
    held = 0
    for (_, ta), (_, tb) in zip(a, b, strict=True):
        assert_tables_agree(ta, tb, atol=1e-9)
        held += int(np.any(ta.radius_m[ta.valid] != 0.15))
    assert held > 50  # the fit held on many ticks


def test_fixed_reports_the_filters_table_with_the_assumed_radius() -> None:
    run = pass_by("fixed", 0.3, (2.0, 0.65))
    for _, table in run:
        assert np.all(table.radius_m[table.valid] == 0.15)
        assert np.all(np.isnan(table.radius_m[~table.valid]))


def test_extent_options_are_checked() -> None:
    with pytest.raises(ValueError, match="extent"):
        KalmanOptions(extent="round")
    with pytest.raises(ValueError, match="extent_memory_s"):
        KalmanOptions(extent_memory_s=0.0)
    with pytest.raises(ValueError, match="extent_min_m"):
        KalmanOptions(extent_min_m=0.2)  # above the assumed 0.15 m
    assert dataclasses.replace(KalmanOptions(), extent="fixed").extent == "fixed"


def test_the_no_echo_check_answers_alike_for_the_fits_own_ids_and_an_equal_copy() -> None:
    """``unchanged`` takes the fits' own read-only id array by identity: its answer must be the
    one the full comparison gives for an equal, writable copy of the ids, tick by tick."""
    sensor = make_sensor("sonar", SonarConfig())
    tracker = make_tracker(
        PerceptionConfig(method="kalman", options={"extent": "estimated"}), sensor
    )
    state, c0 = tracker.init(1), np.array([[[2.0, 0.65]]])
    answers, shared = [], 0
    for k in range(int(12.0 / DT)):
        t = k * DT
        pose = np.array([[SPEED * t, 0.0, 0.0]])
        world = WorldSnapshot(t, c0, np.zeros((1, 1, 2)), np.array([[0.3]]), np.ones((1, 1), bool))
        readings = sensor.read(pose, world, np.array([5], np.uint64), k, t - DT, t)
        inp = TrackerInput(t, readings, world, pose, pose, np.array([[1.0, 0.0]]))
        if state.extent is not None:
            ids = state.track_id
            shared += int(state.extent.track_id is ids)
            fast = unchanged(state.extent, ids, inp)
            assert fast == unchanged(state.extent, ids.copy(), inp), f"tick {k}"
            answers.append(fast)
        state = tracker.update(state, inp)
    assert shared > 100 and any(answers) and not all(answers)  # both answers, both paths
