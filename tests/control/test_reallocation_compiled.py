"""The wheel monitor's numba kernel against its numpy reference, tick by tick."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from mecanav.control.reallocation import MonitorState, ReallocationOptions, WheelMonitor
from mecanav.model import dynamics
from mecanav.model.params import RobotParams


def _drive(params: RobotParams, compiled: bool, ticks: int = 60) -> list[MonitorState]:
    """Monitor states of 8 worlds driven by random torques, wheel (i % 4) dead from tick 20."""
    rng = np.random.default_rng(11)
    n, period = 8, 0.02
    monitor = WheelMonitor(ReallocationOptions(), params, period, compiled=compiled)
    ms, state = monitor.init(n), np.zeros((n, 6))
    state[:, 2] = rng.uniform(-np.pi, np.pi, n)
    factor = np.ones((n, 4))
    out = []
    for k in range(ticks):
        tau = rng.uniform(-0.4, 0.4, size=(n, 4))
        ms, tau = monitor.step(ms, state, tau, k * period)
        out.append(ms)
        if k == 20:
            factor[np.arange(n), np.arange(n) % 4] = 0.0
        state = dynamics.advance(state, tau * factor, 0.01, 2, params, compiled=False)
    return out


@pytest.mark.parametrize("offset", [False, True])
def test_compiled_observation_matches_the_reference(params: RobotParams, offset: bool) -> None:
    if offset:
        params = dataclasses.replace(params, com_offset_x_m=0.02, com_offset_y_m=-0.01)
    ref, fast = _drive(params, compiled=False), _drive(params, compiled=True)
    for a, b in zip(ref, fast, strict=True):
        np.testing.assert_array_equal(a.effectiveness, b.effectiveness)
        np.testing.assert_array_equal(a.samples, b.samples)
        np.testing.assert_array_equal(a.detected_s, b.detected_s)
        for name in ("s_gg", "s_gd", "s_dd", "s_qq"):
            np.testing.assert_allclose(getattr(a, name), getattr(b, name), rtol=1e-9, atol=1e-15)
    final = fast[-1].effectiveness
    assert np.all(final[np.arange(8), np.arange(8) % 4] == 0.0), "every dead wheel found"
    assert np.sum(final < 1.0) == 8, "and no healthy wheel marked"


def test_compiled_observation_leaves_its_input_unchanged(params: RobotParams) -> None:
    monitor = WheelMonitor(ReallocationOptions(), params, 0.02, compiled=True)
    ms, _ = monitor.step(monitor.init(2), np.zeros((2, 6)), np.full((2, 4), 0.3), 0.0)
    before = {f.name: np.copy(getattr(ms, f.name)) for f in dataclasses.fields(ms)}
    state = dynamics.advance(np.zeros((2, 6)), np.full((2, 4), 0.3), 0.01, 2, params)
    monitor.step(ms, state, np.full((2, 4), 0.3), 0.02)
    for name, value in before.items():
        np.testing.assert_array_equal(getattr(ms, name), value)
