"""The batch simulator: accuracy, determinism, batch independence, goal and contacts."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from mecanav.metrics.run_metrics import summarize
from mecanav.scenario.build import build_batch
from mecanav.scenario.config import Scenario, scenario_from_dict
from mecanav.sim.simulator import SimConfig, run

SHORT = {"shape": "polyline", "points_m": [[0, 0], [1.5, 0], [1.5, 1.0]], "speed_m_s": 0.3}


def _scenario(**sections) -> Scenario:
    return scenario_from_dict({"name": "t", "path": SHORT} | sections)


def test_halving_dt_changes_the_path_by_less_than_a_millimetre() -> None:
    coarse = _scenario(simulation={"dt_s": 0.02, "control_period_s": 0.02})
    fine = _scenario(simulation={"dt_s": 0.01, "control_period_s": 0.02})
    a = run(build_batch([coarse]), coarse.simulation)
    b = run(build_batch([fine]), fine.simulation)
    n = min(len(a.t), len(b.t))
    np.testing.assert_allclose(a.t[:n], b.t[:n])
    gap = np.hypot(*(a.channels["state"][:n, 0, :2] - b.channels["state"][:n, 0, :2]).T)
    assert gap.max() < 1e-3


def test_same_seed_same_trace() -> None:
    sc = _scenario(
        obstacles=[{"radius_m": 0.15, "position_m": [1.0, 0.8], "velocity_m_s": [0.0, -0.1]}]
    )
    a = run(build_batch([sc]), sc.simulation)
    b = run(build_batch([sc]), sc.simulation)
    for key in a.channels:
        np.testing.assert_array_equal(a.channels[key], b.channels[key])


def test_world_of_a_batch_equals_the_world_alone() -> None:
    worlds = [
        _scenario(
            obstacles=[{"radius_m": 0.15, "position_m": [1.0, y], "velocity_m_s": [0.0, -0.1]}],
            simulation={"initial_pose": [0.0, 0.1 * i, 0.0], "seed": i},
        )
        for i, y in enumerate([0.8, 1.2, 2.0, 0.5])
    ]
    worlds.append(_scenario(simulation={"seed": 9}))  # a world with no obstacles in the batch
    batch = run(build_batch(worlds), worlds[0].simulation)
    for i, sc in enumerate(worlds):
        alone = run(build_batch([sc]), sc.simulation).world(0)
        mine = batch.world(i)
        n = len(alone.t)
        assert len(mine.t) == n
        np.testing.assert_array_equal(mine.channels["state"], alone.channels["state"])
        np.testing.assert_array_equal(mine.channels["torque"], alone.channels["torque"])
        a, b = summarize(alone), summarize(mine)
        for key in (
            "name",
            "seed",
            "path_length_m",
            "duration_s",
            "tracking_error_rms_m",
            "min_clearance_m",
        ):
            assert a[key] == b[key]


def test_reaches_goal_on_time() -> None:
    sc = _scenario()
    rec = run(build_batch([sc]), sc.simulation).world(0)
    s = summarize(rec)
    assert s["reached_goal"]
    assert abs(s["duration_s"] - s["reference_duration_s"]) < 0.3  # the last centimetre is slow
    assert s["tracking_error_max_m"] < 0.01
    assert s["min_clearance_m"] is None and not s["collided"]


def test_contact_is_counted_and_run_goes_on() -> None:
    sc = _scenario(obstacles=[{"radius_m": 0.15, "position_m": [0.8, 0.0]}])
    rec = run(build_batch([sc]), sc.simulation).world(0)
    s = summarize(rec)
    assert s["collided"] and s["min_clearance_m"] < 0
    assert s["reached_goal"]  # no contact physics: the robot passes through


def test_timeout_without_goal() -> None:
    sc = _scenario(simulation={"duration_s": 2.0})
    rec = run(build_batch([sc]), sc.simulation).world(0)
    s = summarize(rec)
    assert not s["reached_goal"]
    assert s["duration_s"] == pytest.approx(2.0)


def test_control_period_must_be_a_multiple_of_dt() -> None:
    with pytest.raises(ValueError, match="control_period_s"):
        SimConfig(dt_s=0.02, control_period_s=0.03)


def test_batch_rejects_mixed_paths() -> None:
    a = _scenario()
    b = dataclasses.replace(a, path=dataclasses.replace(a.path, speed_m_s=0.2))
    with pytest.raises(ValueError, match="share"):
        build_batch([a, b])
