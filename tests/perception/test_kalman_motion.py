"""The Kalman tracker's moving-circle fit: a large moving disc's size, place and velocity.

The scenes are read by the real sonar array, the robot driving along +x at 0.28 m/s while one
disc of 0.3 m radius moves at constant velocity (see ``test_kalman_extent.pass_by``).
"""

from __future__ import annotations

import numpy as np
import pytest

from mecanav.perception import PerceptionConfig, make_tracker
from mecanav.perception.base import TrackerInput
from mecanav.perception.kalman import KalmanOptions
from mecanav.perception.kalman.motion import init_motion, record
from mecanav.sensing.base import WorldSnapshot, make_sensor
from mecanav.sensing.sonar import SonarConfig

from .test_kalman_extent import DT, SPEED, assert_tables_agree, nearest, pass_by

RADIUS = 0.3
SCENES = {
    "crossing from the right": ((2.5, -1.5), (0.0, 0.3)),
    "oncoming beside the path": ((4.0, 0.6), (-0.15, 0.0)),
}


def near_rows(run, centre, velocity) -> np.ndarray:
    """(velocity error [m/s], centre error [m], radius [m], speed [m/s]) of the track nearest
    the disc at the ticks its rim is within 0.8 m of the robot's (0.2 m) and the track has 10
    readings."""
    rows = []
    for k, (x, table) in enumerate(run):
        truth = np.asarray(centre) + np.asarray(velocity) * k * DT
        if np.hypot(truth[0] - x, truth[1]) - RADIUS - 0.2 > 0.8:
            continue
        j = nearest(table, truth)
        if j is None or table.n_readings[0, j] < 10:
            continue
        rows.append((
            float(np.hypot(*(table.velocity_m_s[0, j] - velocity))),
            float(np.hypot(*(table.position_m[0, j] - truth))),
            float(table.radius_m[0, j]),
            float(table.speed_m_s[0, j]),
        ))  # fmt: skip
    return np.array(rows)


@pytest.mark.parametrize("scene", sorted(SCENES))
def test_a_large_moving_disc_gets_its_velocity_and_radius(scene: str) -> None:
    centre, velocity = SCENES[scene]
    fixed = near_rows(pass_by("fixed", RADIUS, centre, velocity), centre, velocity)
    est = near_rows(pass_by("estimated", RADIUS, centre, velocity), centre, velocity)
    assert len(fixed) > 200 and len(est) == len(fixed)
    # the filter alone: the assumed radius, its centre and velocity off
    assert np.all(fixed[:, 2] == 0.15)
    assert np.median(fixed[:, 0]) > 0.15 and np.median(fixed[:, 1]) > 0.15
    # the moving fit, where it is reported (a radius other than R0 and a speed): the disc's
    # radius, velocity and centre
    moving = (est[:, 2] != 0.15) & (est[:, 3] > 0.0)
    assert moving.sum() > 100
    assert np.all(np.abs(est[moving, 2] - RADIUS) < 0.05)
    assert np.all(est[moving, 0] < 0.05) and np.all(est[moving, 1] < 0.05)
    # over all these ticks (with those of the filter and of the standing fit, and a moving
    # circle no longer reported a second after its disc left every cone)
    assert np.median(est[:, 0]) < 0.5 * np.median(fixed[:, 0])


def test_the_compiled_moving_fit_equals_the_numpy_fit() -> None:
    centre, velocity = SCENES["crossing from the right"]
    a = pass_by("estimated", RADIUS, centre, velocity, compiled=True)
    b = pass_by("estimated", RADIUS, centre, velocity, compiled=False)
    moving = 0
    for (_, ta), (_, tb) in zip(a, b, strict=True):
        assert_tables_agree(ta, tb, atol=1e-12)
        moving += int(np.any((ta.radius_m[ta.valid] != 0.15) & (ta.speed_m_s[ta.valid] > 0.1)))
    assert moving > 100  # the moving fit held on many ticks


def test_without_the_moving_fit_a_moving_disc_keeps_the_filters_table() -> None:
    centre, velocity = SCENES["crossing from the right"]
    sensor = make_sensor("sonar", SonarConfig())
    options = {"extent": "estimated", "extent_moving": False}
    tracker = make_tracker(PerceptionConfig(method="kalman", options=options), sensor)
    state = tracker.init(1)
    c0, vel = np.array([[centre]]), np.array([[velocity]])
    for k in range(int(8.0 / DT)):
        t = k * DT
        pose = np.array([[SPEED * t, 0.0, 0.0]])
        world = WorldSnapshot(t, c0 + vel * t, vel, np.array([[RADIUS]]), np.ones((1, 1), bool))
        readings = sensor.read(pose, world, np.array([5], np.uint64), k, t - DT, t)
        state = tracker.update(state, TrackerInput(t, readings, world, pose, pose, [[1.0, 0.0]]))
        assert state.extent.motion is None
        table = tracker.tracks(state)
        assert np.all(table.radius_m[table.valid] == 0.15)


def test_echoes_go_to_their_slots_ring_buffers_in_sensor_order() -> None:
    """Three echoes of one update to slot (0, 1) and one to (1, 0), into buffers of 2: the
    first two of (0, 1) are overwritten in turn, (1, 1) changed track and starts empty."""
    mo = init_motion(2, 2, 2)
    same = np.array([[True, True], [True, False]])
    sp = np.zeros((2, 4, 3))
    sp[..., 0] = np.arange(4.0)  # sensor s at x = s
    ranges = np.array([[1.0, 2.0, 3.0, 4.0], [5.0, 6.0, 7.0, 8.0]])
    t = np.full((2, 2), 7.0)
    rows, sens, slots = np.array([0, 0, 0, 1]), np.array([0, 1, 3, 2]), np.array([1, 1, 1, 0])
    rec, count = record(mo, same, rows, sens, slots, sp, ranges, t)
    np.testing.assert_array_equal(count, [[0, 3], [1, 0]])
    np.testing.assert_array_equal(rec[0, 1, :, 5], [4.0, 2.0])  # 1.0 overwritten by 4.0
    np.testing.assert_array_equal(rec[0, 1, :, 1], [3.0, 1.0])
    np.testing.assert_array_equal(rec[1, 0, 0], [7.0, 2.0, 0.0, 1.0, 0.0, 7.0])
    assert np.all(np.isnan(rec[1, 0, 1])) and np.all(np.isnan(rec[1, 1]))
    assert np.all(np.isnan(rec[0, 0]))


def test_moving_fit_options_are_checked() -> None:
    with pytest.raises(ValueError, match="extent_points"):
        KalmanOptions(extent_points=4)
    with pytest.raises(ValueError, match="extent_speed_std_m_s"):
        KalmanOptions(extent_speed_std_m_s=0.0)
    assert not KalmanOptions(extent_moving=False).extent_moving
