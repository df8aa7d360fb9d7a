"""Tests of the sonar firing schedule: simultaneous and group firing, a disabled array."""

from __future__ import annotations

import numpy as np
import pytest

from mecanav.sensing.sonar import (
    SonarArray,
    SonarConfig,
    SonarLayout,
    due_sensors,
    firing_times,
)


def _count_firings(cfg: SonarConfig, dt: float, duration_s: float) -> np.ndarray:
    counts = np.zeros(cfg.layout.n_sensors, dtype=int)
    t_prev = -dt
    for k in range(round(duration_s / dt) + 1):
        t = k * dt
        counts += due_sensors(t_prev, t, cfg)
        t_prev = t
    return counts


def test_simultaneous_firing() -> None:
    cfg = SonarConfig()
    assert due_sensors(-0.01, 0.0, cfg).all()
    assert not due_sensors(0.0, 0.05, cfg).any()
    assert due_sensors(0.05, 0.06, cfg).all()
    assert cfg.refresh_period_s == pytest.approx(0.06)
    np.testing.assert_array_equal(_count_firings(cfg, 0.01, 1.2), [21] * 6)
    np.testing.assert_allclose(firing_times(cfg, 0.2)[3], [0.0, 0.06, 0.12, 0.18])


def test_group_firing_and_refresh_period() -> None:
    cfg = SonarConfig(firing="groups", cycle_s=0.035)
    assert cfg.refresh_period_s == pytest.approx(0.105)
    np.testing.assert_array_equal(due_sensors(-1e-3, 0.0, cfg), [1, 1, 0, 0, 0, 0])
    np.testing.assert_array_equal(due_sensors(0.0, 0.035, cfg), [0, 0, 1, 0, 0, 1])
    np.testing.assert_array_equal(due_sensors(0.035, 0.07, cfg), [0, 0, 0, 1, 1, 0])
    np.testing.assert_array_equal(due_sensors(0.07, 0.105, cfg), [1, 1, 0, 0, 0, 0])
    assert due_sensors(0.0, 0.2, cfg).all()  # a long tick sees every group
    times = firing_times(cfg, 1.0)
    for s in range(6):
        np.testing.assert_allclose(np.diff(times[s]), 0.105)
    np.testing.assert_allclose(times[2][:2], [0.035, 0.14])
    counts = _count_firings(cfg, 0.01, 1.05)  # 31 slots 0..30 in [0, 1.05]
    np.testing.assert_array_equal(counts, [len(t) for t in firing_times(cfg, 1.05)])
    np.testing.assert_array_equal(counts, [11, 11, 10, 10, 10, 10])


def test_disabled_array_never_fires() -> None:
    cfg = SonarConfig(enabled=False)
    assert not due_sensors(-1.0, 10.0, cfg).any()
    ranges, fired = SonarArray(cfg).ranges(
        np.zeros((2, 3)),
        np.full((2, 1, 2), 1.0),
        np.full((2, 1), 0.15),
        np.ones((2, 1), bool),
        np.arange(2),
        0,
        -1.0,
        0.0,
    )
    assert not fired.any() and np.all(np.isnan(ranges))


def test_groups_ignored_when_firing_simultaneously() -> None:
    cfg = SonarConfig(layout=SonarLayout.from_degrees([(0, 0), (180, 180)]))
    assert cfg.n_groups == 1 and cfg.layout.n_sensors == 2
