"""The kalman tracker's cheap test for an update that leaves the size fits as they are
(``tracker._quiet``) answers True only where ``extent.unchanged`` does."""

from __future__ import annotations

import numpy as np

from mecanav.perception import PerceptionConfig, make_tracker
from mecanav.perception.base import TrackerInput, with_kernels
from mecanav.perception.kalman.extent import unchanged
from mecanav.perception.kalman.tracker import _quiet
from mecanav.sensing.base import WorldSnapshot, make_sensor
from mecanav.sensing.sonar import SonarConfig


def test_quiet_implies_unchanged() -> None:
    sensor = make_sensor("sonar", SonarConfig())
    tracker = with_kernels(make_tracker(PerceptionConfig(method="kalman"), sensor), True)
    tracker.packed_max_worlds = 0  # the stages' shortcut (the packed tick decides in its kernel)
    state, dt = tracker.init(1), 0.02
    centre = np.array([[[2.0, 0.65], [3.0, -0.8]]])
    velocity = np.array([[[0.0, 0.0], [0.0, 0.2]]])
    radius, active = np.array([[0.3, 0.15]]), np.ones((1, 2), dtype=bool)
    quiet = cases = 0
    for k in range(300):
        t = k * dt
        pose = np.array([[0.28 * t, 0.0, 0.0]])
        world = WorldSnapshot(t, centre + velocity * t, velocity, radius, active)
        readings = sensor.read(pose, world, np.array([5], np.uint64), k, t - dt, t)
        inp = TrackerInput(t, readings, world, pose, pose, np.array([[1.0, 0.0]]))
        new = tracker.update(state, inp)
        if state.extent is not None:
            cases += 1
            if _quiet(state.extent, new.track_id, inp):
                quiet += 1
                assert unchanged(state.extent, new.track_id, inp)
                assert new.extent is state.extent
        state = new
    assert cases > 250 and 50 < quiet < cases  # both answers occur
