"""The obstacle-free twin of a scenario: the same run without obstacles and without sensing."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from mecanav.reproduce import VARIANTS, with_method
from mecanav.runner import simulate
from mecanav.scenario.build import obstacle_free_twin
from mecanav.scenario.families import Crossing, crossing_scenario, straight_base
from mecanav.types import MODES


def test_twin_equals_a_run_without_obstacles() -> None:
    sc = crossing_scenario(with_method(straight_base(), "priority"), Crossing(0.2, 1, 4.0, 1.0, 5))
    twin = simulate(obstacle_free_twin(sc))
    plain = simulate(
        dataclasses.replace(with_method(straight_base(), "priority"), simulation=sc.simulation)
    )
    for key in ("state", "ref", "torque"):
        np.testing.assert_array_equal(twin.channels[key], plain.channels[key])
    assert np.all(twin.channels["mode"] == MODES.index("tracking"))


@pytest.mark.parametrize("method", [m for m in VARIANTS if m != "priority_active"])
def test_twin_without_sensing_has_the_states_of_the_twin_with_sensing(method: str) -> None:
    """Without obstacles nothing is seen, so turning the sonars (and with them the tracker) off
    changes no state, also with the dead-reckoned pose and its encoder noise."""
    short = dataclasses.replace(
        with_method(straight_base(length_m=2.0), method),
        perception=dataclasses.replace(
            straight_base().perception, pose_source="odometry", encoder_noise_std_rad_s=0.05
        ),
    )
    sc = crossing_scenario(short, Crossing(0.2, 1, 1.0, 1.0, 7))
    twin = obstacle_free_twin(sc)
    assert twin.obstacles == () and not twin.sonar.enabled and twin.name.endswith("_free")
    assert twin.avoidance == sc.avoidance and twin.simulation == sc.simulation
    sensing = dataclasses.replace(twin, sonar=sc.sonar)
    a, b = simulate(twin), simulate(sensing)
    assert "sonar" not in a.channels and "sonar" in b.channels
    for key in ("state", "ref", "torque", "pose_est", "mode", "progress"):
        np.testing.assert_array_equal(a.channels[key], b.channels[key])
