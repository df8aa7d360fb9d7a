"""Metrics of a benchmark episode, on hand-made recordings whose answers are known."""

from __future__ import annotations

import math

import numpy as np
import pytest

from mecanav.metrics.episode import DANGER_M, EPISODE_METRICS, episode_metrics
from mecanav.sim.recording import Recording

DT = 0.1


def recording(xy: np.ndarray, obstacles=None, radius=0.15, reached=True, mode=None) -> Recording:
    """One world moving through ``xy`` (T, 2) at DT, optional static obstacles (K, 2)."""
    t = np.arange(len(xy)) * DT
    state = np.zeros((len(xy), 1, 6))
    state[:, 0, :2] = xy
    state[:, 0, 3:5] = np.gradient(xy, DT, axis=0)
    channels = {"state": state}
    meta = {"control_period_s": DT, "robot_radius_m": 0.25}
    if obstacles is not None:
        obstacles = np.asarray(obstacles, dtype=float)
        channels["obstacles"] = np.broadcast_to(obstacles, (len(xy), 1, *obstacles.shape)).copy()
        meta["obstacle_radius_m"] = np.full((1, len(obstacles)), radius)
        meta["obstacle_active"] = np.ones((1, len(obstacles)), dtype=bool)
    if mode is not None:
        channels["mode"] = np.asarray(mode, dtype=np.int8)[:, None]
    return Recording(t, channels, np.array([reached]), np.array([len(xy) - 1]), meta)


def straight(length: float = 10.0, speed: float = 0.5) -> np.ndarray:
    n = round(length / speed / DT) + 1
    return np.column_stack([np.linspace(0.0, length, n), np.zeros(n)])


def test_every_metric_is_reported() -> None:
    m = episode_metrics(recording(straight()), recording(straight()))
    assert list(m) == [name for name, _, _ in EPISODE_METRICS]


def test_clear_run_succeeds_without_danger_or_jerk() -> None:
    rec = recording(straight(), obstacles=[[5.0, 1.0]])
    m = episode_metrics(rec, recording(straight()))
    assert m["success"] and not m["collided"] and not m["timeout"]
    assert m["contacts"] == 0 and m["danger_time_s"] == 0.0
    assert m["min_clearance_m"] == pytest.approx(1.0 - 0.4)
    assert m["time_to_goal_s"] == pytest.approx(20.0)
    assert m["path_length_ratio"] == pytest.approx(1.0)
    assert m["extra_length_m"] == pytest.approx(0.0) and m["extra_time_s"] == pytest.approx(0.0)
    assert m["jerk_m2_s6"] == pytest.approx(0.0, abs=1e-12)
    assert m["time_stopped_s"] == 0.0 and m["encounters"] == 0


def test_danger_time_counts_ticks_closer_than_the_threshold() -> None:
    rec = recording(straight(), obstacles=[[5.0, 0.5]])
    m = episode_metrics(rec, None)
    # centre distance below 0.4 + DANGER_M while |x - 5| < sqrt(0.6² - 0.5²), at 0.5 m/s
    half = math.sqrt((0.4 + DANGER_M) ** 2 - 0.5**2)
    assert m["danger_time_s"] == pytest.approx(2 * half / 0.5, abs=DT)
    assert m["min_clearance_m"] == pytest.approx(0.1)
    assert m["path_length_ratio"] is None  # no twin, no comparison


def test_contact_fails_the_episode_even_at_the_goal() -> None:
    rec = recording(straight(), obstacles=[[3.0, 0.0], [7.0, 0.2]])
    m = episode_metrics(rec, recording(straight()))
    assert m["collided"] and not m["success"] and not m["timeout"]
    assert m["contacts"] == 2
    assert m["min_clearance_m"] == pytest.approx(-0.4)


def test_timeout_leaves_the_goal_metrics_empty() -> None:
    rec = recording(straight(5.0), reached=False)
    m = episode_metrics(rec, recording(straight()))
    assert m["timeout"] and not m["success"] and not m["collided"]
    assert m["time_to_goal_s"] is None and m["path_length_ratio"] is None
    assert m["path_length_m"] == pytest.approx(5.0)


def test_detour_against_the_twin() -> None:
    detour = np.vstack(
        [
            straight(4.0)[:-1],
            [[4.0, 0.0], [4.0, 1.0], [6.0, 1.0], [6.0, 0.0]],
            straight(4.0)[1:] + np.array([6.0, 0.0]),
        ]
    )
    m = episode_metrics(recording(detour), recording(straight()))
    assert m["path_length_m"] == pytest.approx(12.0)
    assert m["path_length_ratio"] == pytest.approx(1.2)
    assert m["extra_length_m"] == pytest.approx(2.0)
    assert m["extra_time_s"] == pytest.approx((len(detour) - len(straight())) * DT)


def test_time_stopped_excludes_the_start_at_rest() -> None:
    rest = np.zeros((10, 2))
    go = straight(2.0)
    xy = np.vstack([rest, go, np.repeat(go[-1:], 20, axis=0), go[1:] + np.array([2.0, 0.0])])
    m = episode_metrics(recording(xy), None)
    assert m["time_stopped_s"] == pytest.approx(2.0, abs=2 * DT)


def test_jerk_of_a_cubic_position() -> None:
    t = np.arange(0, 5.0, DT)
    c = 0.02
    rec = recording(np.column_stack([c * t**3, np.zeros_like(t)]))
    rec.channels["state"][:, 0, 3] = 3 * c * t**2  # exact velocity
    assert episode_metrics(rec, None)["jerk_m2_s6"] == pytest.approx((6 * c) ** 2)


def test_encounters_merge_like_the_per_encounter_accounting() -> None:
    xy = straight()
    mode = np.zeros(len(xy), dtype=int)
    mode[20:40] = 1
    mode[45:60] = 2  # back to tracking for 0.5 s: the same encounter
    mode[120:150] = 1
    assert episode_metrics(recording(xy, mode=mode), None)["encounters"] == 2


def test_more_than_one_world_is_refused() -> None:
    rec = recording(straight())
    two = Recording(rec.t, {"state": np.repeat(rec.channels["state"], 2, axis=1)},
                    np.array([True, True]), np.array([5, 5]), rec.meta)  # fmt: skip
    with pytest.raises(ValueError, match="one world"):
        episode_metrics(two, None)
