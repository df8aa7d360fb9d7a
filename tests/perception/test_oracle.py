"""Tests of the oracle tracker: the true obstacles near the robot, stable ids, a local view."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np
import pytest

from mecanav.perception import OracleOptions, PerceptionConfig, make_tracker
from mecanav.perception.base import TrackerInput
from mecanav.runner import simulate
from mecanav.scenario.config import load_scenario
from mecanav.sensing import Readings, WorldSnapshot, make_sensor
from mecanav.sensing.sonar import SonarConfig

from .synthetic import LAYOUT

RIM_M = 0.25
R_OB = 0.15


def _input(t: float, centres: np.ndarray, velocities: np.ndarray, active=None) -> TrackerInput:
    """One world at the origin facing +x, its path along -y, with these obstacles (K, 2)."""
    centres, velocities = np.asarray(centres, float)[None], np.asarray(velocities, float)[None]
    k = centres.shape[1]
    active = np.ones((1, k), bool) if active is None else np.asarray(active)[None]
    centres = np.where(active[..., None], centres, np.nan)
    world = WorldSnapshot(t, centres, velocities, np.full((1, k), R_OB), active)
    readings = Readings(np.full((1, 6), np.nan), np.zeros((1, 6), bool), LAYOUT)
    pose = np.zeros((1, 3))
    return TrackerInput(t, readings, world, pose, pose + 0.3, np.array([[0.0, -1.0]]))


def _oracle(**shared):
    sensor = make_sensor("sonar", SonarConfig())
    return make_tracker(PerceptionConfig(method="oracle", **shared), sensor, RIM_M)


def test_reports_the_truth_within_the_sonar_range_of_the_rim() -> None:
    tracker = _oracle()
    reach = RIM_M + 4.0 + R_OB  # centre distance at which the surface is 4 m from the rim
    centres = [[reach - 0.01, 0.0], [0.0, reach + 0.01], [1.0, 1.0], [0.5, -0.5]]
    velocities = [[0.1, 0.2], [0.0, 0.0], [0.3, 0.0], [-0.2, 0.1]]
    state = tracker.update(tracker.init(1), _input(0.0, centres, velocities, [1, 1, 1, 0]))
    tracks = tracker.tracks(state)
    valid = tracks.valid[0]
    assert valid.sum() == 2  # the far one is out of view, the last slot inactive
    np.testing.assert_array_equal(tracks.position_m[0, :2], np.array(centres)[[0, 2]])
    np.testing.assert_array_equal(tracks.velocity_m_s[0, :2], np.array(velocities)[[0, 2]])
    np.testing.assert_array_equal(tracks.covariance[0, :2], 0.0)
    assert np.isnan(tracks.covariance[0, 2:]).all()
    np.testing.assert_array_equal(tracks.track_id[0, :2], [0, 1])
    # The path runs along -y, its left is +x: +x motion crosses right to left (+1).
    np.testing.assert_array_equal(tracks.direction[0, :2], [1, 1])
    assert tracks.age_s[0, 0] == 0.0 and tracks.n_readings[0, 0] == 1


def test_ids_are_stable_per_obstacle_and_given_in_order_of_first_view() -> None:
    tracker = _oracle()
    state = tracker.init(1)
    far = [10.0, 0.0]
    seen = []
    # Obstacle 1 comes into view first, then obstacle 0; obstacle 1 leaves and comes back.
    for t, c0, c1 in [(0.0, far, [1, 0]), (0.1, [2, 0], [1, 0]), (0.2, [2, 0], far),
                      (0.3, [2, 0], [1.5, 0.5])]:  # fmt: skip
        state = tracker.update(state, _input(t, [c0, c1], [[0, 0], [0, 0]]))
        tracks = tracker.tracks(state)
        seen.append(dict(zip(tracks.position_m[0, tracks.valid[0], 0].tolist(),
                             tracks.track_id[0, tracks.valid[0]].tolist(), strict=True)))  # fmt: skip
    assert seen == [{1.0: 0}, {2.0: 1, 1.0: 0}, {2.0: 1}, {2.0: 1, 1.5: 0}]
    last = tracker.tracks(state)
    np.testing.assert_allclose(last.age_s[0, :2], [0.2, 0.3])
    np.testing.assert_array_equal(last.n_readings[0, :2], [3, 3])


def test_the_nearest_obstacles_fill_the_slots() -> None:
    tracker = _oracle(max_tracks=3)
    centres = [[3.0 - 0.25 * j, 0.5] for j in range(8)]  # nearer with the slot index
    state = tracker.update(tracker.init(1), _input(0.0, centres, np.zeros((8, 2))))
    tracks = tracker.tracks(state)
    np.testing.assert_array_equal(tracks.position_m[0, :, 0], [1.75, 1.5, 1.25])
    with pytest.raises(ValueError, match="t_s: must not decrease"):
        tracker.update(state, _input(-0.1, centres, np.zeros((8, 2))))


def test_range_option_and_without_a_sensor() -> None:
    near = make_tracker(PerceptionConfig(method="oracle", options=OracleOptions(range_m=0.5)))
    state = near.update(near.init(1), _input(0.0, [[0.85, 0.0], [0.95, 0.0]], np.zeros((2, 2))))
    assert near.tracks(state).valid[0].sum() == 1
    blind = make_tracker(PerceptionConfig(method="oracle"))
    with pytest.raises(ValueError, match="range_m"):
        blind.update(blind.init(1), _input(0.0, [[1.0, 0.0]], np.zeros((1, 2))))


def test_oracle_runs_from_a_scenario_file(tmp_path: Path) -> None:
    text = Path("scenarios/paper_example1.toml").read_text()
    path = tmp_path / "oracle.toml"
    path.write_text(text + '\n[perception]\nmethod = "oracle"\n')
    sc = load_scenario(path)
    assert sc.perception.method == "oracle"
    sc = dataclasses.replace(sc, simulation=dataclasses.replace(sc.simulation, duration_s=6.0))
    rec = simulate(sc)
    ids, pos = rec.channels["track_id"][:, 0], rec.channels["track_pos"][:, 0]
    obstacles = rec.channels["obstacles"][:, 0]
    assert set(np.unique(ids[ids >= 0]).tolist()) == {0, 1}
    for k in range(0, len(rec.t), 25):  # every reported track sits on its true obstacle
        for j in np.flatnonzero(ids[k] >= 0):
            assert np.min(np.linalg.norm(obstacles[k] - pos[k, j], axis=1)) == 0.0
